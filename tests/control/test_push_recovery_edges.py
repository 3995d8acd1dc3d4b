"""Push recovery (issue 13) at the edges of the acceptance: early flight, early/late stance.

Each of these cells of the capture map was missed before the replanned flights had to clear
the ground (:data:`pinhop.control.replan.MID_CLEARANCE`): the first remainder that cleared
the ground by a fraction of a millimetre was flown, its foot skimmed the ground for tens of
milliseconds, met it 35-58 ms before the planned touch-down, and two hops later the stance
had no solution (T_st < 0) or the COG fell. Section 4.1 with ``replan_flight`` and
``recovery_objectives``, 14 hops, the push (10 ms) at hop 8; "recovered" is the
acceptance's (completed, within 5 mm within 3 hops).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pinhop.control import replan
from pinhop.control.hopping import ControllerSettings, HoppingController
from pinhop.control.recovery import PushRecovery
from pinhop.experiments.scenario import Scenario, ScenarioResult, run_scenario
from pinhop.model.robot import load_robot
from pinhop.sim.disturbance import Push

HOPS = 14
ON = dataclasses.replace(ControllerSettings(), replan_flight=True, recovery_objectives=True)


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def _run(robot, phase: str, impulse: float, fraction: float) -> ScenarioResult:
    push = Push(impulse=(impulse, 0.0), phase=phase, hop=8, fraction=fraction)
    scenario = Scenario.steady("push", HOPS, controller=ON, pushes=(push,))
    return run_scenario(scenario, robot, progress=False)



@pytest.mark.parametrize(("phase", "impulse", "fraction"), [
    ("flight", 3.0, 0.05),   # just after the take-off: the foot is still near the ground
    ("flight", 6.0, 0.15),
    ("stance", 2.0, 0.95),   # just before the take-off: seen in the flight after it
    ("stance", -3.0, 0.05),  # just after the touch-down
])
def test_edge_push_recovered(robot, phase, impulse, fraction):
    result = _run(robot, phase, impulse, fraction)
    assert result.recovered(), result.summary()


def test_replanned_flights_clear_the_ground(robot):
    """Every remainder flown after an early-flight push keeps the foot clear of the ground.

    Until its last ``LATE_WINDOW`` the foot is at least ``APPROACH * s^2`` (s: the time to
    the touch-down; at most ``MID_CLEARANCE``) above the ground, reached at
    ``CLEARANCE_RISE`` from where it was at the replan, and the pushed flight
    lands within 10 ms of the remainder's touch-down (it met the ground 51 ms early before).
    """
    captured: list[HoppingController] = []
    flown: list[replan.FlightRemainder] = []
    original_init = HoppingController.__init__
    original_plan = replan.plan_remainder
    original_replan = PushRecovery._replan_flight
    chosen: list[replan.FlightRemainder] = []

    def capture(self, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
        original_init(self, *args, **kwargs)
        captured.append(self)

    def record(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        out = original_plan(*args, **kwargs)
        flown.append(out)
        return out

    def replan_flight(self, ctrl, record, state, **kwargs):  # noqa: ANN001, ANN003, ANN202
        original_replan(self, ctrl, record, state, **kwargs)
        if record.index == 8 and self._remainder is not None:
            chosen.append(self._remainder)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(HoppingController, "__init__", capture)
        patch.setattr(PushRecovery, "_replan_flight", replan_flight)
        patch.setattr("pinhop.control.recovery.plan_remainder", record)
        result = _run(robot, "flight", 3.0, 0.05)
    assert result.completed, result.summary()
    params = robot.params
    for plan in flown:
        end = plan.duration - replan.LATE_WINDOW
        u = np.linspace(0.0, end, 81)
        heights = plan.foot_height(params, u)
        approach = np.minimum(replan.APPROACH * (plan.duration - u) ** 2, replan.MID_CLEARANCE)
        required = np.minimum(min(0.0, heights[0]) - replan.GROUND_TOLERANCE
                              + replan.CLEARANCE_RISE * u, approach)
        assert np.all(heights >= required - 1e-6), (plan.state.time, float(heights.min()))
    recovery = captured[-1]._recovery
    assert recovery is not None and recovery.replans.get(8, 0) >= 1, recovery.replans
    hop = captured[-1].records[8]
    assert chosen, "hop 8 was not replanned"
    final = chosen[-1]
    landed = hop.touchdown_time - hop.takeoff_time
    assert abs(landed - final.touchdown_time) < 0.01, (landed, final.touchdown_time)
