"""The closed loops of sections 4.1 and 4.2 with the touch-down kernels on and off.

The kernels (tests/planning/test_touchdown_kernels.py) agree with their Python references
to round-off; here the whole loop shows what that is worth: footholds and stance times move
by at most 1e-9 m and 1e-9 s (measured: 1.4e-13 m and 2.3e-13 s on 4.1, 2.6e-14 m on 4.2),
the same number of steps and events.
"""

from __future__ import annotations

import numpy as np
import pytest
from native_support import require_kernels, require_native

from pinhop.control.hopping import HoppingController
from pinhop.experiments.paper import steady_state_config, transition_config
from pinhop.model.robot import load_robot
from pinhop.planning import touchdown_kernels
from pinhop.sim.log import TOUCHDOWN
from pinhop.sim.simulator import Simulator, event_driven


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def _run(robot, config, hops: int):
    controller = HoppingController(robot, list(config.hops), config.controller)
    q0, v0 = controller.initial_state()
    seen = [0, 0]

    @event_driven
    def stop(observation, events):
        if len(events) != seen[0]:
            seen[1] += sum(1 for e in events[seen[0]:] if e.kind == TOUCHDOWN)
            seen[0] = len(events)
        return seen[1] >= hops

    result = Simulator(robot, progress=False).run(controller, q0, v0, 60.0, stop=stop)
    assert result.failure is None, result.failure
    feet = np.array([r.foothold for r in controller.records if r.foothold is not None])
    stances = np.array([r.stance.duration for r in controller.records if r.stance is not None])
    return feet, stances, len(result.log.t), len(result.events)


@pytest.mark.parametrize(
    ("make", "hops"), [(steady_state_config, 20), (transition_config, 8)], ids=["4.1", "4.2"]
)
def test_the_loop_moves_by_round_off_only(robot, make, hops):
    require_native()
    require_kernels()
    assert touchdown_kernels.available()
    feet, stances, steps, events = _run(robot, make(hops), hops)
    with touchdown_kernels.enabled(False):
        feet_ref, stances_ref, steps_ref, events_ref = _run(robot, make(hops), hops)
    assert feet.shape == feet_ref.shape == (hops, 2)
    np.testing.assert_allclose(feet, feet_ref, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(stances, stances_ref, rtol=0.0, atol=1e-9)
    assert (steps, events) == (steps_ref, events_ref)
