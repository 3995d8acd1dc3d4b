"""The ZMP window of a JointCommand: the section 3.4 truncation with the step's own R_y."""

from __future__ import annotations

import numpy as np
import pytest

from pinhop.control.interface import JointCommand
from pinhop.errors import ConfigurationError

L_F1, L_F2 = 0.15, 0.05  # foot ahead of / behind the ankle [m]


def _command(**kwargs):
    return JointCommand(tau_ff=(30.0, 0.0, 0.0), **kwargs)


@pytest.mark.parametrize("normal, expected", [(100.0, 15.0), (400.0, 30.0), (0.0, 0.0),
                                              (-5.0, 0.0)])
def test_window_uses_the_force_passed_by_the_backend(normal, expected):
    cmd = _command(zmp_window=(-L_F2, L_F1), ankle_torque_bounds=(-1.0, 1.0))
    # the stale torque bounds are ignored when the backend passes its current R_y
    assert cmd.clip_ankle(30.0, normal) == pytest.approx(expected, abs=1e-12)
    assert cmd.clip_ankle(-30.0, 400.0) == pytest.approx(-L_F2 * 400.0, abs=1e-12)


def test_without_a_force_the_torque_bounds_apply():
    cmd = _command(zmp_window=(-L_F2, L_F1), ankle_torque_bounds=(-1.0, 2.0))
    assert cmd.clip_ankle(30.0) == 2.0
    assert _command().clip_ankle(30.0, 100.0) == 30.0  # no bound at all


def test_fast_constructor_carries_the_window():
    arrays = [np.zeros(3) for _ in range(5)]
    cmd = JointCommand.from_trusted(*arrays, None, (-L_F2, L_F1))
    assert cmd.clip_ankle(100.0, 200.0) == pytest.approx(30.0)


@pytest.mark.parametrize("window", [(0.01, 0.15), (-0.05, -0.01), (float("nan"), 0.1)])
def test_bad_windows_are_rejected(window):
    with pytest.raises(ConfigurationError, match="zmp_window"):
        _command(zmp_window=window)
