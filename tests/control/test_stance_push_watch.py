"""The stance watch's force balance on its own (issue 13, pinhop.control.stance_recovery)."""

from __future__ import annotations

import numpy as np
import pytest

from pinhop.control.stance_recovery import ForceBalance, StanceWatchSettings
from pinhop.errors import ConfigurationError


def _balance(times: np.ndarray, momentum: np.ndarray, force: np.ndarray) -> ForceBalance:
    balance = ForceBalance()
    for t, p, f in zip(times, momentum, force, strict=True):
        balance.add(float(t), float(p), float(f))
    return balance


def test_balance_holds_without_a_push() -> None:
    """A momentum that the ground force explains leaves the balance where it was.

    The momentum of a force 40 sin(30 t) N sampled every 2 ms: the trapezoids' error over
    12 ms is below 1e-3 N s (second order in the step).
    """
    times = np.arange(0.0, 0.1, 2e-3)
    force = 40.0 * np.sin(30.0 * times)
    momentum = 3.0 + 40.0 / 30.0 * (1.0 - np.cos(30.0 * times))
    balance = _balance(times, momentum, force)
    assert abs(balance.change(0.016, 0.004)) < 1e-3


def test_balance_sees_a_push() -> None:
    """An impulse of 3 N s over 10 ms moves the balance by 3 N s once it is over."""
    times = np.arange(0.0, 0.1, 2e-3)
    force = np.full_like(times, -20.0)
    pushed = np.clip((times - 0.04) / 0.01, 0.0, 1.0) * 3.0
    momentum = 1.0 - 20.0 * times + pushed
    balance = ForceBalance()
    changes = []
    for t, p, f in zip(times, momentum, force, strict=True):
        balance.add(float(t), float(p), float(f))
        changes.append(balance.change(0.016, 0.004))
    changes = np.array(changes)
    assert np.max(np.abs(changes[times < 0.04])) < 1e-9
    assert np.max(changes) == pytest.approx(3.0, abs=1e-9)
    assert balance.since(0, 0.004) == pytest.approx(3.0, abs=1e-9)


def test_balance_ignores_a_repeated_sample() -> None:
    """The same instant twice (a call without a new observation) is one sample."""
    balance = ForceBalance()
    balance.add(0.0, 1.0, 5.0)
    balance.add(0.0, 1.0, 5.0)
    balance.add(2e-3, 1.01, 5.0)
    assert len(balance.residuals) == 2
    assert balance.change(0.016, 0.004) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(("field", "value"), [("impulse_tolerance", 0.0), ("window", 0.0),
                                              ("average", -1.0), ("check_period", 1.0)])
def test_settings_refuse_bad_numbers(field: str, value: float) -> None:
    with pytest.raises(ConfigurationError, match=field):
        StanceWatchSettings(**{field: value})
