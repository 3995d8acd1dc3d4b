"""One source of truth: gravity and parameters follow the model, one default foot motion,
one planner per robot, option strings as enums, one touch-down pipeline."""

from __future__ import annotations

import gc
import json
import weakref

import numpy as np
import pytest

from pinhop.control.hopping import ControllerSettings
from pinhop.errors import ConfigurationError, ModelError
from pinhop.model.robot import load_robot
from pinhop.planning.flight import (
    PAPER_OBJECTIVE,
    PAPER_TAKEOFF,
    PAPER_TOUCHDOWN,
    Clearance,
    ClearanceTime,
    FlightSettings,
    FootMotion,
    Update,
    Zeta3Star,
    plan_flight,
    planner_for,
)
from pinhop.planning.impact import ImpactMethod
from pinhop.planning.sequence import HopSpec, plan_hops
from pinhop.planning.touchdown import plan_touchdown


def _paper_plan(robot, **kwargs):
    return plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN, **kwargs)


def test_parameters_and_plans_follow_the_model_gravity():
    robot = load_robot()
    before = _paper_plan(robot)
    robot.model.gravity.linear = np.array([0.0, -9.5, 0.0])
    assert robot.params.gravity == 9.5
    after = _paper_plan(robot)
    fresh = _paper_plan(load_robot(gravity=9.5))
    # the same flight as a robot loaded with g = 9.5, not the g = 9.81 plan
    assert after.T_fl == fresh.T_fl and after.mu_G == fresh.mu_G
    assert after.Ydot_G_to != before.Ydot_G_to
    assert after.foot_motion.yddot == -2.0 * 9.5
    robot.model.gravity.linear = np.array([0.0, 0.0, 0.0])
    with pytest.raises(ModelError, match="gravity"):
        _ = robot.params


def test_default_foot_motion_is_the_same_with_and_without_a_foot_motion():
    robot = load_robot(gravity=9.0)
    implicit, explicit = _paper_plan(robot), _paper_plan(robot, foot_motion=FootMotion())
    assert implicit.foot_motion == explicit.foot_motion == FootMotion(-1.0, 0.0, 0.0, -18.0)
    assert implicit.mu_G == explicit.mu_G


def test_one_planner_per_robot_held_weakly():
    robot = load_robot()
    assert planner_for(robot) is planner_for(robot)
    other = load_robot()
    assert planner_for(other) is not planner_for(robot)
    # parameter sets share a planner by value
    assert planner_for(robot.params) is planner_for(other.params)
    ref = weakref.ref(planner_for(other))
    del other
    gc.collect()
    assert ref() is None, "the planner outlived its robot"


def test_option_strings_are_enums():
    s = FlightSettings(update="paper", zeta3_star="previous")
    assert s.update is Update.PAPER and s.zeta3_star is Zeta3Star.PREVIOUS
    assert s == FlightSettings(update=Update.PAPER, zeta3_star=Zeta3Star.PREVIOUS)
    assert s.update == "paper" and json.dumps(s.update) == '"paper"'
    assert Clearance(time="apex").time is ClearanceTime.APEX
    assert ControllerSettings(impact_method="kkt-2d").impact_method is ImpactMethod.KKT_2D
    for make, fragment in (
        (lambda: FlightSettings(update="newton"), "FlightSettings.update must be one of"),
        (lambda: FlightSettings(zeta3_star="x"), "FlightSettings.zeta3_star"),
        (lambda: ControllerSettings(impact_method="x"), "impact_method must be one of"),
        (lambda: Clearance(time="soon"), "Clearance.time"),
    ):
        with pytest.raises(ConfigurationError, match=fragment):
            make()


def test_the_sequencer_runs_the_touchdown_pipeline(robot):
    spec = HopSpec(PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN)
    first, _ = plan_hops(robot, [spec, spec], check_limits=False)
    q, v, _ = first.flight.touchdown_state_q_v_a()
    nxt = plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
                      takeoff_foot=first.foothold)
    alone = plan_touchdown(robot, q, v, first.flight, nxt)
    assert first.stance_time == alone.stance_time
    np.testing.assert_array_equal(first.post_impact_acceleration, alone.post_impact_acceleration)
    np.testing.assert_array_equal(
        first.stance.theta1.coefficients, alone.stance.theta1.coefficients
    )
