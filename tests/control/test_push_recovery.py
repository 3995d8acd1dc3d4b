"""Push recovery (issue 13): pushes in flight and stance recovered within 3 hops.

Section 4.1's run (the controller keeps the nominal model), 14 hops, a horizontal impulse
on the body over 10 ms at hop 8 (the foothold loop has settled by then). "Recovered" is the
acceptance's: the run completes and the steps are back within 5 mm of the objective within
3 hops (:meth:`ScenarioResult.hops_to_recover`). Each switch is also shown doing the work:
the same push fails (or takes longer) without it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pinhop.control.hopping import ControllerSettings, HoppingController
from pinhop.control.recovery import RecoverySettings
from pinhop.errors import ConfigurationError
from pinhop.experiments.scenario import Scenario, ScenarioResult, run_scenario
from pinhop.model.robot import load_robot
from pinhop.sim.disturbance import Push

HOPS = 14

ON = dataclasses.replace(ControllerSettings(), replan_flight=True, recovery_objectives=True)


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def _run(robot, phase: str, impulse: float, fraction: float,
         settings: ControllerSettings, hops: int = HOPS) -> ScenarioResult:
    push = Push(impulse=(impulse, 0.0), phase=phase, hop=8, fraction=fraction)
    scenario = Scenario.steady("push", hops, controller=settings, pushes=(push,))
    return run_scenario(scenario, robot, progress=False)




@pytest.mark.parametrize("impulse", [6.0, -6.0])
@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.9])
def test_flight_push_recovered(robot, impulse, fraction):
    result = _run(robot, "flight", impulse, fraction, ON)
    assert result.recovered(), result.summary()


@pytest.mark.parametrize("impulse", [3.0, -3.0])
@pytest.mark.parametrize("fraction", [0.1, 0.9])
def test_stance_push_recovered(robot, impulse, fraction):
    result = _run(robot, "stance", impulse, fraction, ON)
    assert result.recovered(), result.summary()


@pytest.mark.parametrize("impulse", [6.0, -6.0])
def test_flight_push_fails_without_replanning(robot, impulse):
    """The same mid-flight push without the flight watch is not recovered (issue 13).

    The default controller gives up (T_st < 0) or tips; with the recovery objectives alone
    the steps stay tens of millimetres off.
    """
    baseline = _run(robot, "flight", impulse, 0.5, ControllerSettings())
    assert not baseline.completed, baseline.summary()
    off = _run(robot, "flight", impulse, 0.5, dataclasses.replace(ON, replan_flight=False))
    assert not off.recovered(), off.summary()


def test_replan_flight_alone_recovers_a_flight_push(robot):
    alone = dataclasses.replace(ControllerSettings(), replan_flight=True)
    result = _run(robot, "flight", 6.0, 0.5, alone)
    assert result.recovered(), result.summary()


def test_recovery_objectives_alone_speed_up_a_stance_push(robot):
    """An early stance push: 5 hops to recover by default, at most 3 with the objectives."""
    baseline = _run(robot, "stance", 3.0, 0.1, ControllerSettings())
    assert not baseline.recovered(), baseline.summary()
    alone = dataclasses.replace(ControllerSettings(), recovery_objectives=True)
    result = _run(robot, "stance", 3.0, 0.1, alone)
    assert result.recovered(), result.summary()


def test_pushed_hop_replanned_and_not_integrated(robot):
    """The watch replans the pushed flight only, and the foothold loop skips its error."""
    captured: list[HoppingController] = []
    original = HoppingController.__init__

    def capture(self, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
        original(self, *args, **kwargs)
        captured.append(self)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(HoppingController, "__init__", capture)
        result = _run(robot, "flight", 6.0, 0.5, ON, hops=11)
    assert result.completed, result.summary()
    recovery = captured[-1]._recovery
    assert recovery is not None
    assert set(recovery.replans) == {8}, recovery.replans
    assert 8 in recovery.disturbed


def test_unpushed_run_unchanged_with_recovery_on(robot):
    """No push: nothing is replanned, and the steps equal the default controller's.

    The schedules expire every check period, so a compiled backend ends its steps there
    too: the runs agree to round-off (1e-9 m), not bit for bit.
    """
    scenario = Scenario.steady("nominal", 12)
    base = run_scenario(scenario, robot, progress=False)
    on = run_scenario(dataclasses.replace(
        scenario, experiment=dataclasses.replace(scenario.experiment, controller=ON)),
        robot, progress=False)
    a = np.array([h.step_length for h in base.experiment.hops])
    b = np.array([h.step_length for h in on.experiment.hops])
    np.testing.assert_allclose(b, a, rtol=0.0, atol=1e-9)


def test_recovery_settings_validated():
    with pytest.raises(ConfigurationError, match="check_period"):
        RecoverySettings(check_period=0.0)
    with pytest.raises(ConfigurationError, match="foothold_step"):
        RecoverySettings(foothold_step=-0.01)
    with pytest.raises(ConfigurationError):
        dataclasses.replace(ControllerSettings(), recovery="fast")
