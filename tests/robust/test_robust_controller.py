"""The controller's additions of issue 13, each on its own (pinhop.control.robust)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pinhop.control.estimation import BodyMassEstimator, with_body_mass
from pinhop.control.hopping import ControllerSettings, HoppingController
from pinhop.control.robust import robust_settings
from pinhop.errors import ConfigurationError
from pinhop.experiments.paper import steady_state_config
from pinhop.experiments.scenario import Scenario, TerrainSurprise, run_scenario
from pinhop.model.robot import load_robot
from pinhop.sim.mismatch import RobotMismatch

ESTIMATE = ControllerSettings(estimate_body_mass=True)


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def test_one_flight_gives_the_body_mass_of_the_simulated_robot(robot):
    result = run_scenario(Scenario.steady("heavy", 2, controller=ESTIMATE,
                                          mismatch=RobotMismatch.body(mass=1.2)), robot)
    planner = result.experiment
    assert planner.ok
    # the flight is ballistic and the geometry right: the estimate from the logged take-off
    # and touch-down states is exact up to round-off (measured 1e-15 relative)
    true_mass = 1.2 * robot.model.inertias[3].mass
    estimator = BodyMassEstimator(robot)
    log, events = planner.log, planner.log.events
    t0, t1 = events[0].time, events[1].time
    rows = [int(np.searchsorted(log.t, t)) for t in (t0, t1)]
    assert estimator.add_flight(t0, log.q[rows[0]], log.v[rows[0]], t1, log.q[rows[1]],
                                log.v[rows[1]])
    assert estimator.body_mass == pytest.approx(true_mass, rel=1e-9)


def test_the_estimate_removes_the_steady_error_of_a_20_percent_heavier_body(robot):
    # issue 13 acceptance: 200 hops, mean step error over the last 100 below 1 mm
    mismatch = RobotMismatch.body(mass=1.2)
    plain = run_scenario(Scenario.steady("heavy", 200, mismatch=mismatch), robot)
    estimated = run_scenario(Scenario.steady("heavy", 200, controller=ESTIMATE,
                                             mismatch=mismatch), robot)
    assert plain.completed and plain.mean_error > 0.02  # measured 31.4 mm: the 20 mm cap
    assert estimated.completed
    assert estimated.mean_error < 1e-3  # measured 0.0 mm (below 1e-4 mm)
    assert estimated.hops_to_recover() <= 3  # only the first flight, on the nominal model


def test_the_estimate_changes_nothing_on_the_nominal_robot(robot):
    config = steady_state_config(10)
    plain = run_scenario(Scenario("plain", config), robot)
    estimated = run_scenario(Scenario("estimated", steady_state_config(10, controller=ESTIMATE)),
                             robot)
    steps = [h.step_length for h in plain.experiment.hops]
    again = [h.step_length for h in estimated.experiment.hops]
    np.testing.assert_allclose(again, steps, rtol=0, atol=1e-9)


def test_with_body_mass_changes_model_and_parameters_together(robot):
    heavy = with_body_mass(robot, 10.0)
    assert heavy.model.inertias[3].mass == 10.0 and heavy.params.body.mass == 10.0
    ratio = 10.0 / robot.params.body.mass
    assert heavy.params.body.inertia == pytest.approx(ratio * robot.params.body.inertia)
    assert pin.computeTotalMass(heavy.model) == pytest.approx(heavy.params.total_mass)
    assert robot.model.inertias[3].mass == robot.params.body.mass  # the nominal untouched


def test_a_pushed_flight_is_not_used(robot):
    from pinhop.sim.disturbance import Push

    push = Push(impulse=(-2.0, 0.0), phase="flight", hop=1, fraction=0.2)
    result = run_scenario(Scenario.steady("pushed", 3, pushes=(push,)), robot)
    log, events = result.experiment.log, result.experiment.log.events
    takeoffs = [e.time for e in events if e.kind == 1]
    touchdowns = [e.time for e in events if e.kind == 0]
    estimator = BodyMassEstimator(robot)
    for k in range(3):
        rows = [int(np.searchsorted(log.t, t)) for t in (takeoffs[k], touchdowns[k])]
        used = estimator.add_flight(takeoffs[k], log.q[rows[0]], log.v[rows[0]], touchdowns[k],
                                    log.q[rows[1]], log.v[rows[1]])
        assert used == (k != 1), (k, estimator.last_residual)
    assert estimator.rejected == 1
    assert estimator.least_squares == pytest.approx(robot.model.inertias[3].mass, rel=1e-9)
    assert estimator.body_mass is None  # the nominal mass, within its standard error: kept


def test_an_implausible_or_short_flight_gives_no_estimate(robot):
    estimator = BodyMassEstimator(robot)
    q, v = HoppingController(robot, steady_state_config(1).hops).initial_state()
    assert not estimator.add_flight(0.0, q, v, 0.01, q, v)  # too short
    assert estimator.body_mass is None


def test_a_push_is_not_rejected_only_a_surprise_of_the_ground(robot):
    from pinhop.sim.disturbance import Push

    push = Push(impulse=(-2.0, 0.0), phase="flight", hop=3, fraction=0.3)
    runs = [run_scenario(Scenario.steady("p", 8, controller=c, pushes=(push,)), robot)
            for c in (ControllerSettings(), ControllerSettings(foothold_reject=0.005))]
    np.testing.assert_array_equal(runs[0].step_errors, runs[1].step_errors)


def test_rejected_step_errors_leave_the_foothold_loop_alone(robot):
    # an unknown 2 cm step of the ground at hop 3: the foothold loop learnt a 10 mm
    # correction from it and the step after was 10.8 mm off; rejected, it is 0.1 mm off
    surprise = TerrainSurprise(first=3, every=100)
    plain = run_scenario(Scenario.steady("s", 6, surprise=surprise), robot)
    rejecting = run_scenario(Scenario.steady(
        "s", 6, controller=ControllerSettings(foothold_reject=0.005), surprise=surprise), robot)
    assert plain.completed and rejecting.completed
    assert plain.disturbed == (3,)
    assert plain.step_errors[3] > 0.01 and rejecting.step_errors[3] > 0.01  # the surprise
    assert plain.step_errors[4] > 5e-3  # measured 10.8 mm
    assert rejecting.step_errors[4] < 1e-3  # measured 0.12 mm


def test_robust_settings_switch_the_additions_on_and_the_defaults_keep_them_off():
    default = ControllerSettings()
    assert not default.estimate_body_mass and default.foothold_reject is None
    robust = robust_settings()
    assert robust.estimate_body_mass and robust.foothold_reject == 0.005
    assert robust.gains == default.gains


@pytest.mark.parametrize("kwargs", [{"foothold_reject": 0.0}, {"foothold_reject": float("nan")},
                                    {"step_correction_limit": -1.0},
                                    {"step_correction_limit": 0.5}])
def test_bad_robust_settings_are_refused(kwargs):
    with pytest.raises(ConfigurationError):
        ControllerSettings(**kwargs)
