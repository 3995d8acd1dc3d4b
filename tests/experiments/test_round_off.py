"""The closed loop is a smooth function of its initial state: round-off stays round-off.

Before the simulator ended its steps on the controller's schedule expiry, the stance's end
(the switch to the next flight's references) fell on the first step past it: a jump of up
to one step in the switch time, so a 1e-12 perturbation grew ~30x per hop to 0.3 mm after
a dozen hops and the step lengths wandered by +-1 mm. These tests pin that down.
"""

from __future__ import annotations

import numpy as np

from pinhop.control.hopping import HoppingController
from pinhop.experiments.paper import steady_state_config
from pinhop.model.robot import load_robot
from pinhop.sim.simulator import Simulator, event_driven

HOPS = 20


def _footholds(robot, controller, q0, v0):
    @event_driven
    def stop(observation, events):
        done = sum(1 for e in events if e.kind == 0) >= HOPS
        return observation.time + 0.02 if done else False

    result = Simulator(robot, progress=False).run(controller, q0, v0, 12.0, stop=stop)
    assert result.ok, result.failure
    return result, np.array([e.foot for e in result.events if e.kind == 0])


def test_a_tiny_perturbation_stays_tiny_over_20_hops():
    robot = load_robot()
    config = steady_state_config(HOPS)
    runs = []
    for eps in (0.0, 1e-12):
        controller = HoppingController(robot, list(config.hops), config.controller)
        q0, v0 = controller.initial_state()
        v0[3] += eps  # the knee rate, 1e-12 rad/s
        runs.append(_footholds(robot, controller, q0, v0)[1])
    moved = np.abs(runs[1] - runs[0]).max()
    # 1e-9 m: measured 5e-14 m; with the quantised switch it was 3e-4 m
    assert moved < 1e-9, f"footholds moved {moved:.3g} m for a 1e-12 rad/s perturbation"


def test_the_stance_ends_on_a_step_and_the_steps_settle_on_the_objective():
    robot = load_robot()
    config = steady_state_config(HOPS)
    controller = HoppingController(robot, list(config.hops), config.controller)
    q0, v0 = controller.initial_state()
    result, feet = _footholds(robot, controller, q0, v0)
    # every stance's end (the switch to the next flight) is a logged instant
    t = result.log.t
    for record in controller.records[:-1]:
        assert record.stance is not None and record.touchdown_time is not None
        end = record.touchdown_time + record.stance.duration
        assert np.min(np.abs(t - end)) < 1e-12, f"no step ends at the stance end {end:.6f} s"
    # with a smooth closed loop the foothold outer loop settles the steps on 0.4 m
    # (measured: within 0.01 mm from the 10th hop on; the first hops carry the transient)
    steps = np.diff(feet[:, 0])
    assert np.abs(steps[10:] - 0.4).max() < 5e-5, np.round(1e3 * steps, 3)
