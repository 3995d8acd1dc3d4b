"""The touch-down of issue 13's timing items (pinhop.control.landing), each setting on its own.

Closed-loop runs are shorter than the acceptance's 200 hops (the 200-hop figures are
bench/robustness.py's, quoted in the README); each setting is run on and off on the same case.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pinhop.control.hopping import ControllerSettings
from pinhop.control.landing import (
    LATE_WINDOW,
    SPEED_TOLERANCE,
    TouchdownFilter,
    descending_motion,
    extend_late,
    late_rate_scale,
    measured_touchdown,
    planned_states,
)
from pinhop.control.observation import ContactInfo, Observation
from pinhop.control.robust import (
    LANDING_DESCENT,
    LANDING_LATE_WINDOW,
    landing_settings,
    robust_settings,
)
from pinhop.errors import ConfigurationError
from pinhop.experiments.scenario import Scenario, TerrainSurprise, run_scenario
from pinhop.model.coordinates import paper_to_q, paper_to_v
from pinhop.model.robot import load_robot
from pinhop.planning.flight import (
    PAPER_OBJECTIVE,
    PAPER_TAKEOFF,
    PAPER_TOUCHDOWN,
    FootMotion,
    KickFactors,
    plan_flight,
)
from pinhop.planning.touchdown import plan_touchdown
from pinhop.sim.ground import GroundParameters
from pinhop.sim.mismatch import RobotMismatch
from pinhop.sim.sensors import SensorModel

NOISE = dict(angle_noise=5e-3, rate_noise=5e-2, foot_noise=2e-3, delay=2e-3, sample_period=1e-3)


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def plan(robot):
    return plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN)


def _steps_after(result) -> list[float]:
    errors = result.step_errors
    return [float(errors[h + 1]) for h in result.disturbed if h + 1 < errors.size]


# -- the pieces -----------------------------------------------------------------------------

def test_descending_motion_keeps_the_horizontal_motion():
    assert descending_motion(None, 0.2) == FootMotion(-1.0, -0.2, 0.0, None)
    assert descending_motion(FootMotion(-0.5, 0.0, 1.0, -3.0), 0.3) == FootMotion(
        -0.5, -0.3, 1.0, -3.0)
    assert descending_motion(None, 0.0) is None
    kick = KickFactors()
    assert descending_motion(kick, 0.2) is kick


def test_a_descending_plan_lands_with_the_foot_going_down(robot):
    plan = plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
                       foot_motion=descending_motion(None, 0.2))
    _, ydot = plan.foot(plan.T_fl, 1)
    assert float(ydot) == pytest.approx(-0.2, abs=1e-5)  # the theta3 residual: 1.1e-6 m/s
    heights = plan.foot(np.linspace(0.9 * plan.T_fl, plan.T_fl, 50))[1]
    assert np.all(np.diff(heights) < 0.0)  # no skim: it only goes down to the ground


def test_extend_late_continues_the_references_smoothly(robot, plan):
    from pinhop.control.hopping import HoppingController
    from pinhop.experiments.config import PAPER_HOP

    table = HoppingController(robot, [PAPER_HOP])._flight_references(plan)
    longer = extend_late(table, plan, 0.02)
    n = table.q_ref.shape[0]
    np.testing.assert_array_equal(longer.q_ref[:n], table.q_ref)
    assert longer.duration == pytest.approx(table.duration + 0.02, abs=table.step)
    # beyond T_fl the angles go on at the touch-down rates scaled to hold the foot's x:
    # Xdot_G + a (Xdot_F - Xdot_G) = 0, a = 1 / 2 for section 4.1 (Xdot_F = -nu)
    alpha = late_rate_scale(plan)
    xdot_g = plan.touchdown.cog_velocity[0]
    assert xdot_g + alpha * (plan.touchdown.foot_velocity[0] - xdot_g) == pytest.approx(0.0)
    assert alpha == pytest.approx(0.5, abs=0.01)
    np.testing.assert_allclose(longer.v_ref[n:] - alpha * table.v_ref[-1], 0.0, atol=1e-12)
    steps = np.diff(longer.q_ref[n - 1:], axis=0)
    np.testing.assert_allclose(steps - table.step * longer.v_ref[n:], 0.0, atol=1e-12)
    np.testing.assert_array_equal(longer.tau_ff[n:] - table.tau_ff[-1], 0.0)


def _observation(time: float, row: np.ndarray) -> Observation:
    q = paper_to_q(row[2], row[3], row[4], row[0], row[1])
    v = paper_to_v(q, *row[5:])
    return Observation(time, q, v, ContactInfo(False, q[:2].copy(), np.zeros(2)))


def test_the_filter_recovers_the_state_under_noise(plan):
    rng = np.random.default_rng(42)
    times = np.arange(0.05, plan.T_fl, 1e-3)
    truth = planned_states(plan, times)
    offset = np.array([1e-3, -5e-4, 2e-3, -1e-3, 3e-3, 0.01, -0.02, 0.1, -0.05, 0.02])
    scale = np.array([2e-3, 2e-3, 5e-3, 5e-3, 5e-3, 0.02, 0.02, 5e-2, 5e-2, 5e-2])
    filt = TouchdownFilter(extended=True)
    for t, row in zip(times, truth, strict=True):
        filt.add(_observation(t, row + offset + scale * rng.standard_normal(10)))
    last = truth[-1] + offset
    q_raw = paper_to_q(*last[2:5], last[0], last[1] - 1.0)  # a touch-down sample far below
    q, v, time = filt.estimate(plan, 0.0, plan.T_fl, q_raw, np.zeros(5))
    expected_q = paper_to_q(last[2], last[3], last[4], last[0], last[1])
    expected_v = paper_to_v(expected_q, *last[5:])
    # a line through 120 samples: the end point has ~0.18 of one sample's noise
    np.testing.assert_allclose(q[:2], expected_q[:2], atol=1.5e-3)
    np.testing.assert_allclose(q[4:], expected_q[4:], atol=3e-3)
    np.testing.assert_allclose(v[2:], expected_v[2:], atol=0.03)
    assert times[-1] <= time <= plan.T_fl


def test_planned_states_hold_the_shape_after_the_late_window(plan):
    window = 0.01
    times = plan.T_fl + np.array([0.0, 0.5 * window, 0.999 * window, 2.0 * window])
    moving = planned_states(plan, times)  # references that go on and on
    held = planned_states(plan, times, window)
    np.testing.assert_array_equal(held[:3], moving[:3])
    cog = np.asarray(plan.touchdown.cog_velocity)
    np.testing.assert_allclose(held[3, 5:7], cog)  # the foot with the COG, the shape still
    np.testing.assert_array_equal(held[3, 7:], 0.0)
    at_end = planned_states(plan, np.array([plan.T_fl + window]))[0]
    np.testing.assert_allclose(held[3, :5], at_end[:5] + window * held[3, 5:], atol=1e-12)


def test_the_filter_keeps_the_sample_when_it_has_too_few(plan):
    filt = TouchdownFilter()
    row = planned_states(plan, np.array([0.1]))[0]
    filt.add(_observation(0.1, row))
    filt.add(_observation(0.2, row))  # the same sample seen again is one sample
    q, v = np.arange(6.0), np.arange(5.0)
    assert filt.samples == 2
    out = filt.estimate(plan, 0.0, 0.15, q, v)
    assert out[0] is q and out[1] is v and out[2] == 0.15


def test_measured_touchdown_is_eq_28_on_the_measured_speed(robot, plan):
    q, v, _ = plan.touchdown_state_q_v_a()
    nxt = plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
                      takeoff_foot=(float(q[0]), float(q[1])))
    same = measured_touchdown(robot, q, v, plan, nxt, require_compression=False)
    paper = plan_touchdown(robot, q, v, plan, nxt, require_compression=False)
    assert same.stance_time == paper.stance_time  # the planned speed: within tolerance
    slow = v.copy()
    slow[:2] -= 0.1 * (v[:2] / np.linalg.norm(v[:2]))  # a flight gone wrong
    slower = measured_touchdown(robot, q, slow, plan, nxt, require_compression=False)
    assert slower.stance_time != paper.stance_time
    assert SPEED_TOLERANCE < 0.1


def test_settings_validate_and_default_off():
    settings = ControllerSettings()
    assert (settings.landing_descent, settings.touchdown_filter, settings.sensor_delay,
            settings.measured_stance_time) == (0.0, False, 0.0, False)
    with pytest.raises(ConfigurationError, match="landing_descent"):
        ControllerSettings(landing_descent=-0.1)
    with pytest.raises(ConfigurationError, match="sensor_delay"):
        ControllerSettings(sensor_delay=0.5)
    with pytest.raises(ConfigurationError, match="late_window"):
        ControllerSettings(late_window=0.0)
    assert settings.late_window == LATE_WINDOW and not settings.late_references
    landing = landing_settings(sensor_delay=2e-3)
    assert landing.landing_descent == LANDING_DESCENT and landing.touchdown_filter
    assert landing.estimate_body_mass and landing.measured_stance_time
    assert landing.late_references and landing.late_window == LANDING_LATE_WINDOW


# -- the closed loop: each setting on and off -----------------------------------------------

def test_measured_stance_time_survives_a_20_percent_lighter_body(robot):
    # issue 13 (a): the first flight, planned on the nominal model, lands 56 mm short and
    # 36 ms early; with the paper's eq. (28) the stances after it cannot be planned.
    mismatch = RobotMismatch.body(mass=0.8)
    off = run_scenario(Scenario.steady("light", 30, controller=robust_settings(),
                                       mismatch=mismatch), robot)
    measured = dataclasses.replace(robust_settings(), measured_stance_time=True)
    on = run_scenario(Scenario.steady("light", 30, mismatch=mismatch, controller=measured), robot)
    assert not off.completed  # measured: T_st < 0 after hop 3
    assert on.completed
    assert np.mean(on.step_errors[-10:]) < 1e-3  # measured below 1e-4 mm from hop 9 on


def test_the_landing_settings_pass_both_body_masses(robot):
    for mass in (0.8, 1.2):
        result = run_scenario(Scenario.steady("mass", 30, controller=landing_settings(),
                                              mismatch=RobotMismatch.body(mass=mass)), robot)
        assert result.completed, mass
        assert np.mean(result.step_errors[-10:]) < 1e-3, mass


def test_a_descending_touchdown_takes_unknown_steps_of_the_ground(robot):
    # issue 13 (c): +-2 cm every 3 hops; the step after each surprise back within 5 mm
    off = run_scenario(Scenario.steady("steps", 30, controller=robust_settings(),
                                       surprise=TerrainSurprise()), robot)
    on = run_scenario(Scenario.steady("steps", 30, surprise=TerrainSurprise(),
                                      controller=dataclasses.replace(
                                          robust_settings(), landing_descent=LANDING_DESCENT)),
                      robot)
    assert on.completed and off.completed
    assert max(_steps_after(off)) > 5e-3  # measured 6.4 mm (tangential landing)
    assert max(_steps_after(on)) < 5e-3  # measured 1.9 mm (60 hops)


@pytest.mark.parametrize("seed", [1, 2])
def test_the_filter_takes_noise_and_a_delay(robot, seed):
    # issue 13 (b): 5e-3 rad, 5e-2 rad/s, 2 mm, 2 ms delay at 1 kHz: mean step error < 5 mm
    sensors = SensorModel(**NOISE, seed=seed)
    descending = dataclasses.replace(robust_settings(), landing_descent=LANDING_DESCENT,
                                     sensor_delay=2e-3, late_references=True)
    off = run_scenario(Scenario.steady("noise", 40, controller=descending, sensors=sensors),
                       robot)
    filtered = dataclasses.replace(descending, touchdown_filter=True)
    on = run_scenario(Scenario.steady("noise", 40, sensors=sensors, controller=filtered), robot)
    assert on.completed
    mean_on = float(np.mean(on.step_errors[-20:]))
    assert mean_on < 5e-3  # measured 1.0 - 2.0 mm over 60 hops, seeds 1-3
    assert not off.completed or float(np.mean(off.step_errors[-20:])) > 2.0 * mean_on


def test_the_landing_changes_nothing_without_noise_after_the_start(robot):
    # the default controller's results are the paper's (tests/experiments/test_paper.py);
    # the landing settings converge to the same 0.4 m steps on the nominal robot
    result = run_scenario(Scenario.steady("nominal", 20, controller=landing_settings()), robot)
    assert result.completed
    assert np.abs(result.step_errors[-5:]).max() < 1e-4


def test_a_known_delay_dates_the_touchdown_when_the_foot_landed(robot):
    from pinhop.sim.log import TOUCHDOWN

    sensors = SensorModel(delay=2e-3, sample_period=1e-3)
    lags = {}
    for told in (0.0, 2e-3):
        result = run_scenario(Scenario.steady("late", 6, sensors=sensors, controller=(
            ControllerSettings(sensor_delay=told))), robot)
        assert result.completed
        events = [e.time for e in result.experiment.simulation.log.events if e.kind == TOUCHDOWN]
        records = [r.touchdown_time for r in result.experiment.records]
        lags[told] = np.array(records) - np.array(events[: len(records)])
    # seen a sample period (1 ms) plus the delay late; told the delay, only the sampling
    assert np.all(lags[0.0] >= 2e-3 - 1e-9) and np.all(lags[0.0] <= 3e-3 + 1e-9)
    assert np.all(lags[2e-3] >= -1e-9) and np.all(lags[2e-3] <= 1e-3 + 1e-9)


def test_a_short_late_window_takes_the_soft_ground(robot):
    # issue 13: k = 3e4 N/m; every flight lands 16 - 18 ms late there. References that go
    # on 40 ms past T_fl move the leg on, the foot lands short, the foothold loop saturates
    # and eq. (28) fails (T_st < 0 at hop 11); held after 10 ms the run completes.
    ground = GroundParameters.critically_damped(3e4)
    runs = {}
    for window in (LATE_WINDOW, LANDING_LATE_WINDOW):
        settings = dataclasses.replace(landing_settings(), late_window=window)
        runs[window] = run_scenario(Scenario.steady("soft", 30, controller=settings,
                                                    ground=ground), robot)
    assert not runs[LATE_WINDOW].completed
    short = runs[LANDING_LATE_WINDOW]
    assert short.completed
    assert float(np.mean(np.abs(short.step_errors[-10:]))) < 2e-3  # measured 0.000 mm

