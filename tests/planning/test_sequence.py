"""Hop sequencer: flight k, impact, stance k joining flight k+1 (sections 4.1 and 4.2).

Run with ``-s`` to see the limit tables of the section 4.1 hop and the section 4.2 transition.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pinhop.errors import ConfigurationError
from pinhop.model.coordinates import a_to_paper, q_to_paper, v_to_paper
from pinhop.planning.flight import (
    PAPER_OBJECTIVE,
    PAPER_TAKEOFF,
    PAPER_TOUCHDOWN,
    HopObjective,
)
from pinhop.planning.limits import check_stance_limits, stance_inverse_dynamics
from pinhop.planning.sequence import HopSpec, plan_hops, steady_hops, transition_hops
from pinhop.planning.stance import plan_stance, stance_forward_dynamics

PAPER_SPEC = HopSpec(PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN)


@pytest.fixture(scope="module")
def steady(robot):
    return plan_hops(robot, steady_hops(PAPER_SPEC, 3), takeoff_foot=(-0.3, 0.1))


@pytest.fixture(scope="module")
def transition(robot):
    return plan_hops(robot, transition_hops(PAPER_SPEC, factor=1.2, before=1, after=2))


def _paper_triple(q, v, a):
    return (
        np.array(q_to_paper(q)),
        np.array(v_to_paper(q, v)),
        np.array(a_to_paper(q, v, a)),
    )


@pytest.mark.parametrize("case", ["steady", "transition"])
def test_stance_ends_where_the_next_flight_starts(robot, case, request):
    hops = request.getfixturevalue(case)
    for hop, nxt in zip(hops[:-1], hops[1:], strict=True):
        stance = hop.stance
        q_end, v_end, a_end = stance.state(stance.duration)
        q_to, v_to, a_to = nxt.flight.takeoff_state_q_v_a()
        got = _paper_triple(q_end, v_end, a_end)
        want = _paper_triple(q_to, v_to, a_to)
        for label, g, w in zip(("theta", "thetadot", "thetaddot"), got, want, strict=True):
            # 1e-9: quintic end values (rounding ~1e-13 on accelerations of order 300 rad/s^2)
            np.testing.assert_allclose(
                g, w, atol=1e-9, err_msg=f"{case} hop {hop.index}: {label} at stance end"
            )
        # and starts at the post-impact state of this hop's touch-down
        q0, v0, a0 = stance.state(0.0)
        np.testing.assert_allclose(pin.difference(robot.model, q0, hop.impact.q), 0.0, atol=1e-12)
        np.testing.assert_allclose(v0, hop.impact.v_plus, atol=1e-12)
        np.testing.assert_allclose(a0, hop.post_impact_acceleration, atol=1e-9)
    assert hops[-1].stance is None and hops[-1].stance_time is None


def test_footholds_accumulate(steady, transition):
    for hops, start in ((steady, (-0.3, 0.1)), (transition, (0.0, 0.0))):
        x, y = start
        for hop in hops:
            np.testing.assert_allclose(hop.takeoff_foot, (x, y), atol=1e-6)
            x += hop.spec.objective.step_length
            y += hop.spec.objective.step_height
            # the foot lands on its foothold up to the flight's theta3 residual (1e-6 rad)
            np.testing.assert_allclose(
                hop.foothold, (x, y), atol=1e-6, err_msg=f"hop {hop.index}: foothold"
            )
            x, y = hop.foothold


def test_steady_state_section_4_1(steady):
    first, second = steady[0], steady[1]
    # the paper prints T_st = 0.2 s (one digit)
    assert round(first.stance_time, 1) == 0.2, f"T_st = {first.stance_time:.6f} s"
    # steady state: the same stance every hop (up to the foothold shift)
    np.testing.assert_allclose(second.stance_time, first.stance_time, rtol=1e-9)
    t = first.stance.sample_times(11)
    for k in range(3):
        np.testing.assert_allclose(
            first.stance.angles(t)[k],
            second.stance.angles(t)[k],
            atol=1e-6,
            err_msg=f"steady stances differ in polynomial {k}",
        )


def test_inverse_dynamics_of_the_planned_stance(robot, steady):
    stance = steady[0].stance
    q, v, a = stance.state(stance.sample_times(21))
    data = robot.create_data()
    for k in range(q.shape[0]):
        tau, reaction = stance_inverse_dynamics(robot, q[k], v[k], a[k], data)
        a_fd, r_fd = stance_forward_dynamics(robot, q[k], v[k], tau, data)
        # 1e-9: forward dynamics driven by the computed torques, accelerations ~300 rad/s^2
        np.testing.assert_allclose(a_fd, a[k], atol=1e-9, err_msg=f"sample {k}")
        np.testing.assert_allclose(r_fd, reaction, atol=1e-9, err_msg=f"sample {k}")
    # t = 0: the torques are the ones held from touch-down (that is how a+ was computed)
    tau0, _ = stance_inverse_dynamics(robot, *stance.start)
    np.testing.assert_allclose(tau0, steady[0].touchdown_torques, atol=1e-9)


@pytest.mark.parametrize("case", ["steady", "transition"])
def test_reaction_vanishes_smoothly_at_take_off(robot, case, request):
    hops = request.getfixturevalue(case)
    weight = robot.params.total_mass * robot.params.gravity
    for hop in hops[:-1]:
        report = hop.limits
        assert report.lift_off, f"{case} hop {hop.index}: R(T_st) = {report.reaction[-1]}"
        # take-off accelerations from eqs. (4)-(6) <=> no ground force; 1e-9 of the weight
        np.testing.assert_allclose(report.reaction[-1], 0.0, atol=1e-9 * weight)
        np.testing.assert_allclose(report.torques[-1, 0], 0.0, atol=1e-9 * weight)
        assert report.reaction_rate_takeoff[1] < 0.0, "R_y must decrease into lift-off"
        # R_y > 0 over the whole stance before lift-off, falling monotonically at the end
        assert np.all(report.reaction[:-1, 1] > 0.0)
        tail = report.reaction[-10:, 1]
        assert np.all(np.diff(tail) < 0.0), f"R_y near lift-off: {tail}"
        assert np.all(np.isfinite(report.zmp)) and np.all(np.isfinite(report.friction_ratio))


def test_limits_of_sections_4_1_and_4_2(steady, transition):
    """Default limits on the section 4.1 stance and the section 4.2 transition stance."""
    cases = (
        ("4.1 steady stance", steady[0]),
        ("4.2 transition stance (1.0 -> 1.2 m/s, 0.40 -> 0.48 m)", transition[0]),
        ("4.2 new steady stance", transition[1]),
    )
    for title, hop in cases:
        report = hop.limits
        print(
            f"\n{title}: T_st = {hop.stance_time:.4f} s, P_F = {hop.impact.P_F} N s, "
            f"energy lost {hop.impact.energy_lost:.4f} J"
        )
        print(report.summary())
        print(
            f"violated: {report.violated or 'none'}; tightest: {report.tightest.name} "
            f"({100 * report.tightest.relative_margin:.1f} % left)"
        )
        # the paper's point: right after impact the COG is behind the foot and the ankle
        # pushes it forward, tau_A < 0 (T_F = -tau_A > 0 on the foot): ZMP behind the ankle
        early = report.times < 0.2 * hop.stance_time
        assert np.min(report.zmp[early]) < 0.0, (
            f"{title}: ZMP right after impact {report.zmp[early]}"
        )
        assert report.check("zmp_heel").time < 0.2 * hop.stance_time
    # the transition needs the larger heel-side torque (its ZMP gets closer to the heel)
    assert transition[0].limits.check("zmp_heel").margin < steady[0].limits.check("zmp_heel").margin


def test_held_torques_keep_the_ground_pushing(robot, steady):
    """ERRATA: post-impact accelerations from the held torques keep R_y > 0; starting the
    stance polynomials from zero accelerations would need the ground to pull early on."""
    hop = steady[0]
    assert hop.limits.check("normal_force").satisfied
    q, v, _ = hop.stance.start
    naive = plan_stance(robot, (q, v, np.zeros(5)), hop.stance.end, hop.stance_time)
    report = check_stance_limits(robot, naive)
    assert "normal_force" in report.violated
    assert report.reaction[0, 1] < 0.0, f"R_y(0) = {report.reaction[0, 1]} N"


def test_step_up_and_down(robot):
    up = HopSpec(HopObjective(1.0, 0.4, 0.03), PAPER_TAKEOFF, PAPER_TOUCHDOWN)
    down = HopSpec(HopObjective(1.0, 0.4, -0.03), PAPER_TAKEOFF, PAPER_TOUCHDOWN)
    hops = plan_hops(robot, [up, down, PAPER_SPEC], check_limits=False)
    np.testing.assert_allclose([h.foothold[1] for h in hops], [0.03, 0.0, 0.0], atol=1e-6)
    assert all(h.limits is None for h in hops)


def test_empty_sequence(robot):
    with pytest.raises(ConfigurationError, match="at least one"):
        plan_hops(robot, [])
