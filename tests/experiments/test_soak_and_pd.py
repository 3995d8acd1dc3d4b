"""The 200-hop soak of section 4.1 (issue 5: no drift) and the pure-PD figures the README states."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinhop.control.hopping import ControllerSettings, TrackingGains
from pinhop.experiments.paper import run_experiment, steady_state_config

SOAK_HOPS = 200
STEP_TOLERANCE = 0.005  # issue 5: every step length 0.40 +- 5 mm
TREND_LIMIT = 0.01  # issue 5: theta3 at touch-down trends by less than 0.01 deg per hop


@pytest.fixture(scope="module")
def soak():
    return run_experiment(steady_state_config(SOAK_HOPS), progress=False)


def test_soak_has_no_drift(soak):
    assert soak.ok, soak.simulation.failure
    theta3 = np.degrees([h.theta3_touchdown for h in soak.hops])
    steps = np.array([h.step_length for h in soak.hops])
    trend = np.polyfit(np.arange(3, SOAK_HOPS), theta3[3:], 1)[0]
    assert abs(trend) < TREND_LIMIT, f"theta3 at touch-down trends by {trend:+.2e} deg/hop"
    worst = np.max(np.abs(steps - 0.4))
    assert worst < STEP_TOLERANCE, f"worst step length error {1e3 * worst:.2f} mm"
    # the last hops are as good as the first steady ones: the spread does not grow
    assert np.std(steps[-50:]) < 2 * np.std(steps[3:53]) + 1e-4


def test_pure_pd_needs_three_times_the_default_gains():
    """Pure PD (no feed-forward) falls at the default gains, completes section 4.1 at 3x.

    The figures asserted are the README's (steps 393-410 mm, velocity >= 0.965 m/s,
    theta3 within 1.4 deg of 80): bounds with a little room (+-2 mm, 0.005 m/s, 0.2 deg)
    so that the test fails if pure PD becomes much worse or the README's claim wrong.
    """
    low = run_experiment(
        steady_state_config(8, controller=ControllerSettings(gains=TrackingGains.pure_pd(1.0))),
        progress=False,
    )
    assert not low.ok and low.simulation.failure is not None
    pd = run_experiment(
        steady_state_config(20, controller=ControllerSettings(gains=TrackingGains.pure_pd(3.0))),
        progress=False,
    )
    assert pd.ok, pd.simulation.failure
    steps = np.array([h.step_length for h in pd.hops])
    assert 0.391 < steps.min() and steps.max() < 0.412, steps
    assert min(h.flight_velocity for h in pd.hops) > 0.96
    assert max(abs(math.degrees(h.theta3_touchdown) - 80.0) for h in pd.hops) < 1.6
