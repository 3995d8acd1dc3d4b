"""One profile for every row of issue 13: the landing and the push recovery together.

:func:`pinhop.control.robust.combined_settings` is :func:`landing_settings` with the flight
watch and the recovery hop. Alone each worked; together the watch's samples (every 2 ms,
noiseless on pinhop's own simulator) were fitted by the touch-down filter, the filter fitted
a replanned flight's deviations from the plan it no longer flies, the recovery's touch-down
ignored ``measured_stance_time``, and a replanned flight's references stopped dead at its
touch-down. Each fix is tested on its own here, then the profile in closed loop (20-30 hops;
the 200-hop figures are ``bench/robustness.py``'s, in the README).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import pinhop.control.landing as landing
from pinhop.control.hopping import HoppingController
from pinhop.control.landing import (
    NOISE_FLOOR,
    SPEED_TOLERANCE,
    TouchdownFilter,
    continue_table,
    extend_late,
    landing_speed,
    late_rate_scale,
    planned_states,
    rate_scale,
)
from pinhop.control.observation import ContactInfo, Observation
from pinhop.control.recovery import PushRecovery, RecoverySettings
from pinhop.control.robust import TAKEOFF_CHECK, combined_settings, landing_settings
from pinhop.errors import ConfigurationError
from pinhop.experiments.config import PAPER_HOP
from pinhop.experiments.scenario import Scenario, ScenarioResult, run_scenario
from pinhop.model.coordinates import paper_to_q, paper_to_v
from pinhop.model.robot import load_robot
from pinhop.planning.flight import PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN, plan_flight
from pinhop.sim.disturbance import Push
from pinhop.sim.ground import GroundParameters
from pinhop.sim.mismatch import RobotMismatch
from pinhop.sim.sensors import SensorModel


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def plan(robot):
    return plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN)


def _observation(time: float, row: np.ndarray) -> Observation:
    q = paper_to_q(row[2], row[3], row[4], row[0], row[1])
    v = paper_to_v(q, *row[5:])
    return Observation(time, q, v, ContactInfo(False, q[:2].copy(), np.zeros(2)))


def _filled(plan, scale: np.ndarray, seed: int = 3) -> tuple[TouchdownFilter, np.ndarray]:
    """A filter fed the plan's last 120 ms at 1 kHz, deviating by a smooth (not linear)
    tracking error plus noise of ``scale``; returns it and the true state at T_fl."""
    rng = np.random.default_rng(seed)
    times = np.arange(plan.T_fl - 0.12, plan.T_fl, 1e-3)
    s = (times - times[0]) / 0.12
    smooth = np.outer(s**3, [2e-4, 5e-5, 1e-2, 3e-3, 1e-4, 0.1, 0.02, 0.4, 0.1, 0.01])
    truth = planned_states(plan, times) + smooth
    filt = TouchdownFilter(extended=True)
    for t, row in zip(times, truth, strict=True):
        filt.add(_observation(t, row + scale * rng.standard_normal(10)))
    end = planned_states(plan, np.array([plan.T_fl]))[0] + smooth[-1]
    return filt, end


NOISE_SCALE = np.array([2e-3, 2e-3, 5e-3, 5e-3, 5e-3, 0.05, 0.05, 0.05, 0.05, 0.05])


def test_noiseless_samples_keep_the_touchdown_sample(plan):
    # the flight watch samples every 2 ms; without noise the sample is exact and a line
    # through a tracking error that is not one is not (12 mrad off in the knee, measured)
    filt, end = _filled(plan, np.zeros(10))
    q_td = paper_to_q(end[2], end[3], end[4], end[0], end[1])
    v_td = paper_to_v(q_td, *end[5:])
    q, v, time = filt.estimate(plan, 0.0, plan.T_fl, q_td, v_td)
    assert q is q_td and v is v_td and time == plan.T_fl
    # the same samples with issue 13's noise are fitted (the estimate is not the sample)
    noisy, _ = _filled(plan, NOISE_SCALE)
    q2, _, _ = noisy.estimate(plan, 0.0, plan.T_fl, q_td, v_td)
    assert q2 is not q_td
    assert NOISE_FLOOR[0] < 2e-3 and NOISE_FLOOR[1] < 5e-3  # below issue 13's sensors


def test_a_stopped_filter_keeps_the_sample_until_reset(plan):
    filt, end = _filled(plan, NOISE_SCALE)
    q_td = paper_to_q(end[2], end[3], end[4], end[0], end[1])
    v_td = paper_to_v(q_td, *end[5:])
    filt.stop()
    q, v, _ = filt.estimate(plan, 0.0, plan.T_fl, q_td, v_td)
    assert q is q_td and v is v_td
    filt.reset()
    assert not filt.stopped and filt.samples == 0


def test_continue_table_is_extend_late_from_the_tables_end(robot, plan):
    table = HoppingController(robot, [PAPER_HOP])._flight_references(plan)
    late = extend_late(table, plan, 0.01)
    scale = rate_scale(float(plan.touchdown.cog_velocity[0]),
                       float(plan.touchdown.foot_velocity[0]))
    assert scale == late_rate_scale(plan)
    again = continue_table(table, table.q_ref[-1], scale * table.v_ref[-1], 0.01)
    # the table's last row is the plan at T_fl (sampled on the grid: to rounding)
    np.testing.assert_allclose(again.q_ref, late.q_ref, atol=1e-9)
    np.testing.assert_allclose(again.v_ref, late.v_ref, atol=1e-9)
    assert again.duration == late.duration
    assert rate_scale(1.0, 2.0) == 1.0  # a foot not behind the COG: the rates unscaled


def test_landing_speed_is_measured_touchdowns_rule():
    assert landing_speed(1.0 + 0.9 * SPEED_TOLERANCE, 1.0) == 1.0
    assert landing_speed(1.0 - 1.1 * SPEED_TOLERANCE, 1.0) == 1.0 - 1.1 * SPEED_TOLERANCE


def test_the_recovery_touchdown_uses_the_measured_speed(robot, plan, monkeypatch):
    # with the watch on, every touch-down is planned by the recovery: it must keep eq. (28)
    # on the measured speed of an unpushed flight gone wrong (measured_stance_time)
    seen = []
    import pinhop.control.recovery as recovery

    def spy(*args, cog_speed=None, **kwargs):
        seen.append(cog_speed)
        return real(*args, cog_speed=cog_speed, **kwargs)

    real = recovery.plan_touchdown
    monkeypatch.setattr(recovery, "plan_touchdown", spy)
    for measured, expected in ((True, "measured"), (False, None)):
        settings = dataclasses.replace(combined_settings(), measured_stance_time=measured)
        ctrl = HoppingController(robot, [PAPER_HOP] * 3, settings)
        q0, v0 = ctrl.initial_state()
        ctrl.reset(Observation(0.0, q0, v0, ContactInfo(False, q0[:2].copy(), np.zeros(2))))
        record = ctrl.records[-1]
        q, v, _ = record.flight.touchdown_state_q_v_a()
        slow = 0.9 * v  # every rate 10 % slower: the COG ~0.1 m/s, not noise
        spec = ctrl._hop_source(1)
        nxt = ctrl._plan_flight(spec, (float(q[0]), float(q[1])))
        seen.clear()
        ctrl._recovery.touchdown(ctrl, record, q.copy(), slow, spec, nxt, None)
        if expected is None:
            assert seen == [None]
        else:
            assert seen[0] is not None and seen[0] < PAPER_OBJECTIVE.velocity - 0.05


def _run(robot, settings, hops, **kwargs) -> ScenarioResult:
    return run_scenario(Scenario.steady("combined", hops, controller=settings, **kwargs),
                        robot, progress=False)


def test_the_profile_is_the_landing_with_the_recovery():
    settings = combined_settings(sensor_delay=2e-3)
    landing = landing_settings(sensor_delay=2e-3)
    recovery = dataclasses.replace(landing.recovery, takeoff_errors=True,
                                   takeoff_check=TAKEOFF_CHECK)
    assert settings == dataclasses.replace(landing, replan_flight=True,
                                           recovery_objectives=True, recovery=recovery,
                                           stance_watch=True)


def test_the_watchs_samples_are_not_fitted_in_closed_loop(robot, monkeypatch):
    # nominal, 20 hops: 0.000 mm from hop 7 on; with the floor at 0 (every sample set
    # fitted) the steps wander by 0.2 - 1.7 mm (the combined profile's 0.68 mm before)
    on = _run(robot, combined_settings(), 20)
    assert on.completed
    assert float(np.max(on.step_errors[8:])) < 1e-5
    monkeypatch.setattr(landing, "NOISE_FLOOR", (0.0, 0.0))
    off = _run(robot, combined_settings(), 20)
    assert float(np.mean(off.step_errors[8:])) > 2e-4


def test_a_replanned_flight_is_not_filtered_in_closed_loop(robot, monkeypatch):
    # +6 N s at 10 % of the flight: recovered in 1 hop; with the filter fitting the
    # replanned flight's deviations from its old plan the stance after it misses and the
    # COG falls below its limit at hop 9
    push = Push(impulse=(6.0, 0.0), phase="flight", hop=8, fraction=0.1)
    on = _run(robot, combined_settings(), 14, pushes=(push,))
    recover = on.hops_to_recover()
    assert on.completed and recover is not None and recover <= 2, on.step_errors
    monkeypatch.setattr(TouchdownFilter, "stop", lambda self: None)
    off = _run(robot, combined_settings(), 14, pushes=(push,))
    assert not off.recovered(), off.summary()


def test_a_replanned_flight_goes_on_past_its_touchdown(robot, monkeypatch):
    # late_references: the remainder's table continues late_window past its touch-down at
    # its touch-down rates scaled to hold the foot's x, as the flight plan's does
    tables = []
    real = PushRecovery._replan_flight

    def spy(self, ctrl, record, state, **kwargs):
        real(self, ctrl, record, state, **kwargs)
        if self._remainder is not None:
            tables.append((self._remainder, ctrl._refs))

    monkeypatch.setattr(PushRecovery, "_replan_flight", spy)
    push = Push(impulse=(-6.0, 0.0), phase="flight", hop=3, fraction=0.5)
    result = _run(robot, combined_settings(), 6, pushes=(push,))
    assert result.completed and tables
    remainder, table = tables[-1]
    window = combined_settings().late_window
    assert table.duration == pytest.approx(remainder.touchdown_time + window, abs=table.step)
    n = int(round(remainder.touchdown_time / table.step)) + 1
    np.testing.assert_allclose(np.diff(table.v_ref[n:], axis=0), 0.0, atol=1e-12)
    assert 0.0 < float(table.v_ref[n, 1] / table.v_ref[n - 1, 1]) < 1.0  # scaled down


@pytest.mark.parametrize(("impulse", "fraction"),
                         [(6.0, 0.05), (6.0, 0.95), (-6.0, 0.45), (-6.0, 0.75), (-4.0, 0.95)])
def test_the_profile_recovers_flight_pushes(robot, impulse, fraction):
    # the ends of the flight and the cells the recovery profile alone missed
    push = Push(impulse=(impulse, 0.0), phase="flight", hop=8, fraction=fraction)
    result = _run(robot, combined_settings(), 14, pushes=(push,))
    assert result.recovered(), result.summary()


def test_the_profile_takes_a_wrong_mass_and_noise(robot):
    heavy = _run(robot, combined_settings(), 30, mismatch=RobotMismatch.body(mass=1.2))
    assert heavy.completed and float(np.mean(heavy.step_errors[-10:])) < 1e-3
    noise = SensorModel(angle_noise=5e-3, rate_noise=5e-2, foot_noise=2e-3, delay=2e-3,
                        sample_period=1e-3, seed=1)
    noisy = _run(robot, combined_settings(sensor_delay=2e-3), 30, sensors=noise)
    assert noisy.completed and float(np.mean(noisy.step_errors[-20:])) < 5e-3


class _Kept:
    """Keeps the controllers run_scenario builds (their recovery's counts)."""

    def __init__(self, monkeypatch):
        import pinhop.experiments.scenario as scenario

        self.made: list[HoppingController] = []
        made = self.made

        class Kept(HoppingController):
            def __init__(self, *args, **kwargs):
                super().__init__(*args, **kwargs)
                made.append(self)

        monkeypatch.setattr(scenario, "HoppingController", Kept)


def test_takeoff_settings_validate_and_default_off():
    settings = RecoverySettings()
    assert not settings.takeoff_errors and settings.takeoff_check == 0.0
    with pytest.raises(ConfigurationError, match="takeoff_check"):
        RecoverySettings(takeoff_check=-0.01)
    with pytest.raises(ConfigurationError, match="takeoff_tolerance"):
        RecoverySettings(takeoff_tolerance=0.0)
    profile = combined_settings().recovery
    assert profile.takeoff_errors and profile.takeoff_check == TAKEOFF_CHECK


def test_a_vertical_departure_is_replanned_in_place_not_as_a_push(robot, monkeypatch):
    # +3 N s upward at 30 % of hop 3's flight: the forward velocity stays on plan. As a
    # take-off error the flight is replanned to its own foothold and not counted as pushed
    kept = _Kept(monkeypatch)
    push = Push(impulse=(0.0, 3.0), phase="flight", hop=3, fraction=0.3)
    runs = {}
    for takeoff in (True, False):
        recovery = dataclasses.replace(combined_settings().recovery, takeoff_errors=takeoff,
                                       takeoff_check=0.0)
        settings = dataclasses.replace(combined_settings(), recovery=recovery)
        runs[takeoff] = (_run(robot, settings, 8, pushes=(push,)), kept.made[-1]._recovery)
    result, watch = runs[True]
    assert result.completed and watch.replans.get(3, 0) >= 1 and 3 not in watch.disturbed
    assert float(result.step_errors[3]) < 5e-3  # measured below 1 mm: its own foothold
    assert 3 in runs[False][1].disturbed


def test_the_takeoff_check_replans_a_soft_grounds_flights(robot, monkeypatch):
    # k = 3e4 N/m: every take-off is fast (as on MuJoCo's default contact) and lands late;
    # the check replans each flight from hop 1 once, and the steps stay within 1 mm
    # (measured 0.87 mm worst over 40 hops; 8.1 mm without the check)
    kept = _Kept(monkeypatch)
    ground = GroundParameters.critically_damped(3e4)
    on = _run(robot, combined_settings(), 20, ground=ground)
    watch = kept.made[-1]._recovery
    assert on.completed and not watch.disturbed
    assert all(watch.replans.get(k, 0) == 1 for k in range(2, 20)), watch.replans
    assert float(np.max(on.step_errors)) < 1.5e-3
    off = _run(robot, dataclasses.replace(combined_settings(), recovery=dataclasses.replace(
        combined_settings().recovery, takeoff_check=0.0)), 20, ground=ground)
    assert float(np.max(off.step_errors)) > 3e-3
