"""The planners' unchecked hot paths equal their checked entry points, which still check."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest

from pinhop.errors import ConfigurationError, InfeasibleHopError
from pinhop.model.robot import Robot
from pinhop.planning.flight import (
    PAPER_OBJECTIVE,
    PAPER_TAKEOFF,
    PAPER_TOUCHDOWN,
    FlightPlan,
    plan_flight,
)
from pinhop.planning.stance import plan_stance, planned_stance
from pinhop.planning.touchdown import plan_touchdown


@pytest.fixture(scope="module")
def plans(robot: Robot) -> tuple[FlightPlan, FlightPlan]:
    first = plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN)
    q_td = first.touchdown_state_q_v_a()[0]
    second = plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
                         takeoff_foot=(float(q_td[0]), float(q_td[1])))
    return first, second


def test_flight_plan_constructor_takes_every_field_in_order() -> None:
    """The storing __init__ has the dataclass's fields, all required: none can go missing."""
    names = [f.name for f in dataclasses.fields(FlightPlan)]
    params = list(inspect.signature(FlightPlan.__init__).parameters.values())[1:]
    assert [p.name for p in params] == names
    assert all(p.default is inspect.Parameter.empty for p in params)


def test_flight_plan_replace_and_frozen(plans: tuple[FlightPlan, FlightPlan]) -> None:
    plan = plans[0]
    changed = dataclasses.replace(plan, K12=plan.K12 + 0.1)
    assert changed.K12 == plan.K12 + 0.1 and changed.T_fl == plan.T_fl
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.K12 = 0.0  # type: ignore[misc]


def test_sample_grid_is_sample_to_the_bit(plans: tuple[FlightPlan, FlightPlan]) -> None:
    plan = plans[1]
    t = np.linspace(0.0, plan.T_fl, 157)
    checked = plan.sample(t, foot=(0, 1, 2))
    fast = plan.sample_grid(t, foot=(0, 1, 2))
    for a, b in zip(checked.angles, fast.angles, strict=True):
        assert np.array_equal(a, b)
    assert np.array_equal(np.array(checked.foot), np.array(fast.foot))
    # and the per-quantity evaluators (Horner and a 24-node rule: equal to round-off)
    z12, z23 = plan.knee_hip_angles(t, 2)
    np.testing.assert_allclose(fast.angles[2][:2], np.array([z12, z23]), rtol=1e-12, atol=1e-9)
    for d in (0, 1, 2):
        np.testing.assert_allclose(fast.angles[d][2], plan.theta3(t, d), rtol=1e-10, atol=1e-10)


def test_sample_still_checks_its_grid(plans: tuple[FlightPlan, FlightPlan]) -> None:
    plan = plans[0]
    with pytest.raises(ConfigurationError, match="ascending"):
        plan.sample(np.array([0.1, 0.05]))
    with pytest.raises(ConfigurationError, match="T_fl"):
        plan.sample(np.array([0.0, 2.0 * plan.T_fl]))


def _touchdown_state(plan: FlightPlan) -> tuple[np.ndarray, np.ndarray]:
    q, v, _ = plan.touchdown_state_q_v_a()
    return q.copy(), v.copy()


def test_plan_touchdown_checks_its_inputs_once(
    robot: Robot, plans: tuple[FlightPlan, FlightPlan]
) -> None:
    first, second = plans
    q, v = _touchdown_state(first)
    bad_q = q.copy()
    bad_q[2] = 2.0  # not a unit (cos, sin) pair
    with pytest.raises(ConfigurationError, match="unit pair"):
        plan_touchdown(robot, bad_q, v, first, second)
    with pytest.raises(ConfigurationError, match="shape"):
        plan_touchdown(robot, q, v[:3], first, second)
    bad_v = v.copy()
    bad_v[4] = np.nan
    with pytest.raises(ConfigurationError, match="NaN"):
        plan_touchdown(robot, q, bad_v, first, second)
    with pytest.raises(ConfigurationError, match="tau"):
        plan_touchdown(robot, q, v, first, second, held_torques=np.full(5, np.nan))
    with pytest.raises(ConfigurationError, match="impact"):
        plan_touchdown(robot, q, v, first, second, impact_method="bouncy")


def test_planned_stance_is_plan_stance(robot: Robot, plans: tuple[FlightPlan, FlightPlan]):
    first, second = plans
    q, v = _touchdown_state(first)
    touchdown = plan_touchdown(robot, q, v, first, second)
    start = (q, touchdown.impact.v_plus, touchdown.post_impact_acceleration)
    end = second.takeoff_state_q_v_a()
    checked = plan_stance(robot, start, end, touchdown.stance_time)
    fast = planned_stance(robot, start, end, touchdown.stance_time)
    assert checked.theta12 == fast.theta12 == touchdown.stance.theta12
    assert checked.theta1 == fast.theta1
    with pytest.raises(InfeasibleHopError, match="positive"):
        planned_stance(robot, start, end, -0.1)
    moving = (q, touchdown.impact.v_plus + np.array([1e-3, 0, 0, 0, 0]), start[2])
    with pytest.raises(InfeasibleHopError, match="at rest"):
        planned_stance(robot, moving, end, touchdown.stance_time)
    with pytest.raises(ConfigurationError):
        plan_stance(robot, (q[:4], start[1], start[2]), end, touchdown.stance_time)


def test_plan_touchdown_takes_a_measured_cog_speed_for_eq_28(
    robot: Robot, plans: tuple[FlightPlan, FlightPlan]
) -> None:
    """``cog_speed`` replaces only Xdot_G^old of eq. (28): the planned speed gives the same
    stance, a faster one the stance time eq. (28) gives for it (the controller's landing and
    push recovery both use it)."""
    from pinhop.planning.stance import stance_time
    from pinhop.planning.touchdown import cog_x

    first, second = plans
    q, v = _touchdown_state(first)
    planned = plan_touchdown(robot, q, v, first, second)
    same = plan_touchdown(robot, q, v, first, second, cog_speed=first.objective.velocity)
    assert same.stance_time == planned.stance_time
    faster = plan_touchdown(robot, q, v, first, second, cog_speed=1.2)
    expected = stance_time(cog_x(robot.params, q),
                           cog_x(robot.params, second.takeoff_state_q_v_a()[0]),
                           1.2, second.objective.velocity)
    assert faster.stance_time == expected
    assert faster.stance_time != planned.stance_time
    np.testing.assert_array_equal(faster.impact.v_plus, planned.impact.v_plus)
