"""The controller plans each stance through the one touch-down pipeline of the planner."""

from __future__ import annotations

import numpy as np
import pytest

from pinhop.control.hopping import HoppingController
from pinhop.model.robot import load_robot
from pinhop.planning.flight import PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN
from pinhop.planning.sequence import HopSpec
from pinhop.planning.touchdown import plan_touchdown
from pinhop.sim.simulator import Simulator


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def test_the_controller_runs_the_touchdown_pipeline(robot):
    """The controller's stance is plan_touchdown's on what it measured (no second copy)."""
    spec = HopSpec(PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN)
    controller = HoppingController(robot, [spec, spec])
    q0, v0 = controller.initial_state()
    Simulator(robot, progress=False).run(controller, q0, v0, 0.3)
    record, nxt = controller.records[0], controller._next_flight
    q = record.touchdown_q.copy()
    q[0], q[1] = record.foothold
    # held torques recomputed from the plan (the controller reuses its last feed-forward)
    recomputed = plan_touchdown(robot, q, record.touchdown_v, record.flight, nxt,
                                require_compression=False)
    np.testing.assert_allclose(recomputed.impact.v_plus, record.predicted_v_plus, rtol=0,
                               atol=1e-12)
    assert recomputed.stance_time == pytest.approx(record.stance.duration, abs=1e-12)
    np.testing.assert_allclose(recomputed.stance.start[2], record.stance.start[2], rtol=1e-9,
                               atol=1e-9)
