"""The evaluation agrees with its parts, and flags each kind of constraint it checks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from pinhop.experiments.paper import PAPER_HOP
from pinhop.feasibility import CONSTRAINTS, Candidate, Evaluator, FeasibilityLimits
from pinhop.model.coordinates import Shape, paper_to_a, paper_to_q, paper_to_v
from pinhop.planning.flight import Clearance, FootMotion, HopObjective, plan_flight
from pinhop.planning.impact import compute_impact, post_impact_acceleration, touchdown_torques
from pinhop.planning.limits import check_stance_limits
from pinhop.planning.sequence import HopSpec
from pinhop.planning.stance import plan_stance

TRANSITION = HopSpec(HopObjective(1.2, 0.48, 0.0), PAPER_HOP.takeoff, PAPER_HOP.touchdown)


def test_paper_hops_and_terrain_steps_are_feasible(evaluator):
    up = dataclasses.replace(PAPER_HOP, objective=HopObjective(1.0, 0.4, 0.03))
    down = dataclasses.replace(PAPER_HOP, objective=HopObjective(1.0, 0.4, -0.03))
    for spec, previous in ((PAPER_HOP, None), (TRANSITION, PAPER_HOP), (TRANSITION, None),
                           (up, PAPER_HOP), (down, PAPER_HOP), (PAPER_HOP, up)):
        result = evaluator.evaluate(spec, previous)
        assert result.feasible, (spec.objective, result.line(), result.violations)
    # the README's numbers for section 4.1 / 4.2 (tests/planning/test_sequence.py, 201 samples)
    steady = evaluator.evaluate(PAPER_HOP)
    assert steady.figures["T_fl"] == pytest.approx(0.2, abs=1e-6)  # README: 0.2000000
    assert steady.figures["T_st"] == pytest.approx(0.19998, abs=1e-4)
    assert steady.figures["zmp_max"] == pytest.approx(0.0666, abs=5e-4)
    assert evaluator.evaluate(TRANSITION, PAPER_HOP).figures["zmp_min"] == pytest.approx(
        -0.0447, abs=5e-4
    )


def _flight_state(plan, t):
    z12, z23 = (float(x) for x in plan.joint_angles(t, 0))
    d12, d23 = (float(x) for x in plan.joint_angles(t, 1))
    a12, a23 = (float(x) for x in plan.joint_angles(t, 2))
    th3 = [float(plan.theta3(t, d)) for d in (0, 1, 2)]
    (x, y), (vx, vy), (ax, ay) = ((float(u) for u in plan.foot(t, d)) for d in (0, 1, 2))
    q = paper_to_q(z12, z23, th3[0], x, y)
    v = paper_to_v(q, vx, vy, d12, d23, th3[1])
    a = paper_to_a(q, v, ax, ay, a12, a23, th3[2])
    return q, v, a


def test_flight_arrays_agree_with_the_plan_and_pinocchio(robot, evaluator):
    """Spectral theta3 vs the plan's quadrature; Newton-Euler torques vs RNEA."""
    spec = dataclasses.replace(PAPER_HOP, objective=HopObjective(1.3, 0.5, 0.02))
    evaluator.evaluate(spec)
    fl = evaluator.last["flights"]
    plan = plan_flight(robot.params, spec.objective, spec.takeoff, spec.touchdown)
    t = evaluator._s * plan.T_fl
    np.testing.assert_allclose(fl.ang[2][0], plan.theta3(t), atol=1e-9, err_msg="theta3")
    np.testing.assert_allclose(fl.z[0][0], plan.joint_angles(t)[0], atol=1e-12)
    np.testing.assert_allclose(fl.foot[1][0], plan.foot(t)[1], atol=1e-9, err_msg="foot")
    assert fl.ang[2][0][-1] == pytest.approx(plan.theta3_touchdown_real, abs=1e-9)
    data = robot.create_data()
    for k in (0, 7, 20, 33, evaluator.samples - 1):
        q, v, a = _flight_state(plan, t[k])
        tau = pin.rnea(robot.model, data, q, v, a)
        # the plan is a free flight: no force on the root, and the joint torques agree
        np.testing.assert_allclose(tau[:3], 0.0, atol=1e-6, err_msg=f"root at sample {k}")
        np.testing.assert_allclose(fl.tau[1:, 0, k], tau[3:], rtol=1e-7, atol=1e-7,
                                   err_msg=f"knee, hip torques at sample {k}")
        assert abs(fl.tau[0, 0, k]) < 1e-6  # the ankle moment vanishes in flight


def test_impact_and_stance_agree_with_the_planners(robot, evaluator):
    result = evaluator.evaluate(TRANSITION, PAPER_HOP)
    last = evaluator.last
    first = plan_flight(robot, PAPER_HOP.objective, PAPER_HOP.takeoff, PAPER_HOP.touchdown)
    second = plan_flight(robot, TRANSITION.objective, TRANSITION.takeoff, TRANSITION.touchdown)
    q, v, a = first.touchdown_state_q_v_a()
    q = q.copy()
    q[0:2] = 0.0  # the stance's foothold: the origin
    impact = compute_impact(robot, q, v, "newton-euler")
    before = int(last["before"][0])
    np.testing.assert_allclose(last["impacts"]["v_plus"][before], impact.v_plus, atol=1e-8)
    own = int(last["own"][0])
    np.testing.assert_allclose(
        (last["impacts"]["p_x"][before], last["impacts"]["p_y"][before]), impact.P_F, atol=1e-8
    )
    tau = touchdown_torques(robot, q, v, a)
    a_plus = post_impact_acceleration(robot, q, impact.v_plus, tau)
    np.testing.assert_allclose(last["impacts"]["a_plus"][before], a_plus[2:], atol=1e-6)
    takeoff = second.takeoff_state_q_v_a()
    T_st = float(last["T_st"][0])
    stance = plan_stance(robot, (q, impact.v_plus, a_plus), takeoff, T_st)
    for j, poly in enumerate((stance.theta12, stance.theta23, stance.theta1)):
        np.testing.assert_allclose(last["stance_coef"][j, 0], poly.coefficients, atol=1e-6)
    # margins vs the 201-sample stance check of planning/limits.py (the grid misses peaks
    # between its points by < 0.5 % of the scale)
    report = check_stance_limits(robot, stance)
    for name in ("zmp_toe", "zmp_heel", "friction", "knee_torque", "hip_torque",
                 "ankle_torque", "knee_power"):
        check = report.check(name)
        if name.endswith(("torque", "power")):
            # ours covers the flight too: at least as tight as the stance's
            assert result.margins[name] <= check.relative_margin + 5e-3, name
            continue
        assert result.margins[name] == pytest.approx(check.relative_margin, abs=5e-3), name
    assert own != before


def test_a_feasible_entry_passes_each_check_on_its_own(robot, evaluator):
    """The paper's hop: the planners with their own checks agree that nothing binds."""
    result = evaluator.evaluate(PAPER_HOP)
    assert result.feasible
    plan = plan_flight(robot, PAPER_HOP.objective, PAPER_HOP.takeoff, PAPER_HOP.touchdown)
    q, v, a = plan.touchdown_state_q_v_a()
    impact = compute_impact(robot, q, v)  # raises unless the ground pushes
    assert impact.ground_pushes and result.margins["impact_percussion"] > 0
    q = q.copy()
    q[0:2] = 0.0
    a_plus = post_impact_acceleration(robot, q, impact.v_plus, touchdown_torques(robot, q, v, a))
    stance = plan_stance(robot, (q, impact.v_plus, a_plus), plan.takeoff_state_q_v_a(),
                         result.figures["T_st"])  # raises on joint limits / leg below ground
    assert check_stance_limits(robot, stance).satisfied
    limits = evaluator.limits
    data = robot.create_data()
    for t in np.linspace(0.0, plan.T_fl, 9):
        q, v, a = _flight_state(plan, t)
        tau = pin.rnea(robot.model, data, q, v, a)[3:]
        assert np.all(np.abs(tau) <= limits.torque[1:])
        assert np.all(np.abs(v[3:]) <= limits.speed[1:])
    assert plan.foot_min > -limits.ground_tolerance


def _only(result, name):
    assert not result.feasible, result.line()
    assert result.binding.constraint == name, (name, result.line(), result.violations)


@pytest.mark.parametrize("name", [f"{j}_{kind}" for j in ("ankle", "knee", "hip")
                                  for kind in ("torque", "speed", "power")] + ["friction"])
def test_a_limit_just_below_the_hops_peak_binds(robot, evaluator, name):
    """Each actuator limit (and friction) set 2 % below what the paper's hop needs."""
    base = evaluator.evaluate(PAPER_HOP)
    limits = evaluator.limits
    used = 1.0 - base.margins[name]  # fraction of the limit the hop uses
    if name == "friction":
        tight = dataclasses.replace(limits, friction=0.98 * used * limits.friction)
    else:
        joint, kind = name.split("_")
        k = ("ankle", "knee", "hip").index(joint)
        values = list(getattr(limits, kind))
        values[k] *= 0.98 * used
        tight = dataclasses.replace(limits, **{kind: tuple(values)})
    result = Evaluator(robot, tight).evaluate(PAPER_HOP)
    _only(result, name)
    assert result.margins[name] == pytest.approx(1.0 - 1.0 / 0.98, rel=2e-2)


@pytest.mark.parametrize("name", ["knee_range", "hip_range"])
def test_a_joint_range_narrower_than_the_hop_binds(robot, evaluator, name):
    """The range's lower end moved to 30 % into the span the hop visits."""
    evaluator.evaluate(PAPER_HOP)
    last = evaluator.last
    j = 0 if name == "knee_range" else 1
    stance = last["stance_coef"][j, 0] @ evaluator._bases[0]
    visited = np.concatenate((last["flights"].z[j][0], stance))
    lo = visited.min() + 0.3 * np.ptp(visited)
    upper = getattr(evaluator.limits, name)[1]
    tight = dataclasses.replace(evaluator.limits, **{name: (lo, upper)})
    _only(Evaluator(robot, tight).evaluate(PAPER_HOP), name)


#: Candidates built to violate one constraint each (inputs found by a seeded random search
#: over 20k candidates, `bench`-style; kept as inputs, the outputs are computed).
BUILT = {
    "flight_time": dict(velocity=1.0, step_length=0.05, step_height=0.0),
    "stance_time": dict(velocity=1.5048, step_length=0.1451, step_height=-0.0612,
                        takeoff=(0.8303, -0.5769, 1.502), touchdown=(1.0514, -0.9265, 1.1555),
                        foot=(-1.0, 0.0944), clearance=0.0299),
    "zmp_toe": dict(velocity=0.5179, step_length=0.3221, step_height=-0.0345,
                    takeoff=(0.6843, 0.0366, 1.7009), touchdown=(1.0528, -0.7259, 1.5669),
                    foot=(-1.0, -0.0718), clearance=0.0335),
    "zmp_heel": dict(velocity=1.3311, step_length=0.6671, step_height=0.012,
                     takeoff=(1.2064, -0.4137, 1.7516), touchdown=(0.8744, -0.7888, 1.7117),
                     foot=(-1.0, -0.5222), clearance=0.0587),
    "foot_clearance": dict(velocity=1.0, step_length=0.4, step_height=0.06),  # a step up
    "normal_force": dict(velocity=0.7599, step_length=0.3788, step_height=-0.0447,
                         takeoff=(0.6156, -0.0872, 1.4264), touchdown=(0.5399, -0.7533, 1.2365),
                         foot=(-1.0, 0.3621), clearance=0.0061,
                         previous=(1.7689, 0.3477, 0.0924), ground_tolerance=1.0),
    # the foot moving up at touch-down: the ground would have to pull it (the foot rises
    # into the foothold from below, so the clearance tolerance is opened for this one)
    "impact_percussion": dict(velocity=1.0, step_length=0.4, step_height=0.0,
                              foot=(-1.0, 0.5), ground_tolerance=1.0),
    # a crouched, backward-leaning touch-down: the knee starts the stance below the foothold
    # (first along the hop; much else is violated later)
    "leg_clearance": dict(velocity=0.613, step_length=0.476, step_height=0.0,
                          takeoff=(1.6531, -1.8168, 1.0923), touchdown=(1.9168, -2.3278, 1.907)),
    # slightly upwards: the ground still pushes, but less than the backward kick needs
    "impact_friction": dict(velocity=1.0, step_length=0.4, step_height=0.0,
                            foot=(-1.0, 0.15), ground_tolerance=1.0),
}


@pytest.mark.parametrize("name", sorted(BUILT))
def test_a_candidate_built_to_violate_a_constraint_is_flagged_with_it(robot, evaluator, name):
    b = dict(BUILT[name])
    tol = b.pop("ground_tolerance", None)
    ev = evaluator if tol is None else Evaluator(
        robot, dataclasses.replace(evaluator.limits, ground_tolerance=tol)
    )
    foot = b.get("foot", (-1.0, 0.0))
    prev = b.get("previous")
    candidate = Candidate(
        HopObjective(b["velocity"], b["step_length"], b["step_height"]),
        Shape(*b["takeoff"]) if "takeoff" in b else PAPER_HOP.takeoff,
        Shape(*b["touchdown"]) if "touchdown" in b else PAPER_HOP.touchdown,
        FootMotion(foot[0], foot[1], 0.0, -2.0 * robot.params.gravity),
        None if "clearance" not in b else Clearance(b["clearance"]),
        None if prev is None else HopObjective(*prev),
    )
    result = ev.evaluate(candidate)
    _only(result, name)
    assert result.binding.margin < 0.0
    assert result.binding.phase in ("stance", "flight", "impact")
    if name == "flight_time":
        assert result.status == "planning_failed" and "eq. (12)" in result.cause


def test_every_constraint_has_a_margin_column(evaluator):
    result = evaluator.evaluate(PAPER_HOP)
    assert set(result.margins) == set(CONSTRAINTS)
    assert all(math.isfinite(v) for v in result.margins.values())


def test_planning_failures_are_results(evaluator):
    # a knee that straightens in flight: the planner refuses, the evaluation reports it
    bad = dataclasses.replace(PAPER_HOP, objective=HopObjective(1.0, 0.8, 0.0),
                              touchdown=Shape.from_degrees(-44, -42.5, 80))
    result = evaluator.evaluate(bad)
    assert result.status == "planning_failed" and not result.feasible
    assert result.binding.constraint == "planning" and "knee" in result.cause
    assert "cannot be planned" in result.line()


def test_limits_come_from_the_urdf(robot):
    limits = FeasibilityLimits.from_robot(robot)
    model = robot.model
    for k, joint in enumerate(("knee", "hip"), start=1):
        iv = model.joints[model.getJointId(joint)].idx_v
        assert limits.torque[k] == model.effortLimit[iv]
        assert limits.speed[k] == model.velocityLimit[iv]
