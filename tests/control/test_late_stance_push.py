"""A push at the end of the stance that goes on into the flight (issue 13), in closed loop.

+3 N s on the body over 10 ms from 92.5 % of the stance after flight 8 (combined_settings()):
the stance watch sees it with less than ``min_remaining`` of the stance left and leaves it to
the flight watch, which watches flight 9 from its take-off. For the first ~6 ms of that
flight the foot is still at the ground and the remainders to the footholds beyond the own
one dip below it; the own foothold's stance misses its margins by far (-2.3). Flying that
one put the next recovery stance at its limits: hops 11 and 12 landed 15.8 and 11.5 mm off
(4 hops to recover). The flight watch now waits a few checks for the further footholds
(pinhop.control.recovery.PushRecovery._replan_flight).
"""

from __future__ import annotations

import pytest

from pinhop.control.robust import combined_settings
from pinhop.experiments.scenario import Scenario, run_scenario
from pinhop.model.robot import load_robot
from pinhop.sim.disturbance import Push


@pytest.fixture(scope="module")
def late_push():
    push = Push(impulse=(3.0, 0.0), phase="stance", hop=8, fraction=0.925)
    return run_scenario(Scenario.steady("late stance push", 16, controller=combined_settings(),
                                        pushes=(push,)), load_robot(), progress=False)


def test_late_stance_push_recovered(late_push):
    """The run completes and the steps are back within 5 mm within 3 hops."""
    assert late_push.completed, late_push.summary()
    assert late_push.recovered(), late_push.summary()


def test_late_stance_push_steps_further(late_push):
    """The pushed flight lands on a recovery foothold ahead of its own (pushed forward).

    Not on the own foothold (0.4 mm off before the fix): at least one foothold step
    (25 mm, ``RecoverySettings.foothold_step``) further.
    """
    hop = next(h for h in late_push.experiment.hops if h.index == 9)
    assert hop.step_length - hop.step_length_planned > 0.025 - 1e-3
