"""The controller's three additions to the paper, each tested on its own.

* touch-down clearance: the executed flight ends above the foothold by the landing dip plus
  the clearance, so a real ground is met after T_fl, not in the dip before it;
* sinkage compensation: with the foot sunk into the ground, the stance references move so
  that the COG stays where the plan (foot at the foothold) puts it;
* foothold outer loop: removes a constant step-length bias; off, the compliant ground's bias
  shows (a closed-loop comparison on section 4.2).
"""

from __future__ import annotations

import numpy as np
import pytest

from pinhop.control.hopping import ControllerSettings, HoppingController
from pinhop.control.interface import ContactInfo, Observation
from pinhop.experiments.paper import run_experiment, transition_config
from pinhop.model.analytic import cog_position
from pinhop.model.robot import load_robot
from pinhop.planning.flight import PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN
from pinhop.planning.sequence import HopSpec

HOP = HopSpec(objective=PAPER_OBJECTIVE, takeoff=PAPER_TAKEOFF, touchdown=PAPER_TOUCHDOWN)


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def _obs(t, q, v, contact=False, force=(0.0, 0.0)):
    q = np.array(q, dtype=float)
    return Observation(float(t), q, np.array(v, dtype=float),
                       ContactInfo(contact, q[:2].copy(), np.array(force, dtype=float)))


@pytest.mark.parametrize("clearance", [0.0, 3e-4, 1e-3])
def test_touchdown_clearance_keeps_the_planned_foot_above_the_foothold(robot, clearance):
    controller = HoppingController(robot, [HOP], ControllerSettings(touchdown_clearance=clearance))
    plan = controller._first_flight
    end = np.linspace(0.75 * plan.T_fl, plan.T_fl, 200)
    lowest = float(np.min(plan.foot(end)[1]))
    if clearance == 0.0:
        # the paper's plan: touch-down is a local maximum, the foot dips below the ground
        assert lowest < -1e-5, f"expected the ERRATA's dip, lowest foot {lowest:.3g} m"
    else:
        # 5e-6 m: raising the landing changes T_fl and the approach, so the raised plan's own
        # dip differs from the nominal one by a few micrometres (measured 2.6e-6 m)
        assert lowest >= clearance - 5e-6, f"lowest foot {lowest:.4g} m, clearance {clearance}"
        assert lowest > 0.0
        assert plan.foot(plan.T_fl)[0] == pytest.approx(0.4, abs=1e-6)  # still on the foothold


def test_sinkage_compensation_keeps_the_cog_where_the_plan_puts_it(robot):
    controller = HoppingController(robot, [HOP, HOP])
    q0, v0 = controller.initial_state()
    controller.reset(_obs(0.0, q0, v0))
    q_td, v_td, _ = controller.records[0].flight.touchdown_state_q_v_a()
    controller.command(_obs(0.2, q_td, v_td, contact=True, force=(0.0, 300.0)))
    stance = controller.records[0].stance
    assert stance is not None
    t = 0.3 * stance.duration
    q_ref, v_ref, _ = controller._refs.at(t)
    sunk = np.array(q_td, dtype=float)
    dx, dy = 2e-5, -4e-4  # the foot 0.4 mm into the ground and 0.02 mm forward
    sunk[0] += dx
    sunk[1] += dy
    sinkage = controller.schedule(_obs(0.2 + t, sunk, v_td, True)).sinkage
    assert sinkage is not None and sinkage.foothold == stance.foothold
    q_comp, v_comp = sinkage.apply(sunk, q_ref, v_ref)
    params = robot.params

    def cog(foot, joints):
        th1, th12, th23 = joints
        return np.array(cog_position(params, foot[0], foot[1], th12, th23, th1 + th12 + th23))

    planned = cog(stance.foothold, q_ref)
    compensated = cog(sunk[:2], q_comp)
    uncompensated = cog(sunk[:2], q_ref)
    # linearised correction: the residual is second order in 0.4 mm (~1e-7 m)
    np.testing.assert_allclose(compensated, planned, atol=5e-7, err_msg="COG with compensation")
    assert np.linalg.norm(uncompensated - planned) > 3e-4  # without it the COG sinks too
    assert q_comp.sum() == pytest.approx(q_ref.sum(), abs=1e-12)  # theta3 unchanged
    np.testing.assert_array_equal(v_comp, v_ref)


def test_foothold_loop_removes_the_step_length_bias():
    """Section 4.2 with and without the loop: the bias is there without it and goes with it.

    Thresholds: the loop-off bias measured here is about +3.5 mm per step at 1.2 m/s;
    with the loop the steady steps stay within 1.5 mm of 0.48 m.
    """
    off = run_experiment(transition_config(6, controller=ControllerSettings(foothold_feedback=0.0)),
                         progress=False)
    on = run_experiment(transition_config(6), progress=False)
    assert off.ok and on.ok
    bias_off = np.mean([h.step_length for h in off.hops[2:]]) - 0.48
    steady_on = np.array([h.step_length for h in on.hops[3:]]) - 0.48
    assert bias_off > 2e-3, f"loop off: bias {1e3 * bias_off:.2f} mm"
    assert np.max(np.abs(steady_on)) < 1.5e-3, f"loop on: errors {1e3 * steady_on} mm"
