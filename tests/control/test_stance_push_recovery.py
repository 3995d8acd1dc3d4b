"""Stance-push recovery (issue 13, pinhop.control.stance_recovery) in closed loop.

Section 4.1's run (the controller keeps the nominal model), a horizontal impulse of
+-3 N s on the body over 10 ms at a phase of the stance after flight 8. The stance watch
(``stance_watch``) on top of the flight-push recovery (``replan_flight``,
``recovery_objectives``). "Recovered" is the acceptance's: the run completes and the steps
are back within 5 mm of the objective within 3 hops.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pinhop.control.hopping import ControllerSettings, HoppingController
from pinhop.control.robust import combined_settings, robust_settings
from pinhop.experiments.scenario import Scenario, ScenarioResult, run_scenario
from pinhop.model.robot import load_robot
from pinhop.sim.disturbance import Push
from pinhop.sim.ground import GroundParameters
from pinhop.sim.sensors import SensorModel

RECOVERY = dataclasses.replace(robust_settings(), replan_flight=True, recovery_objectives=True)
WATCH = dataclasses.replace(RECOVERY, stance_watch=True)
#: Issue 13's sensors: noise on the joints and the foot, a 2 ms delay, 1 ms samples.
NOISE = SensorModel(angle_noise=5e-3, rate_noise=5e-2, foot_noise=2e-3, delay=2e-3,
                    sample_period=1e-3, seed=1)


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def _run(robot, settings: ControllerSettings, hops: int, **kwargs: object
         ) -> tuple[ScenarioResult, HoppingController]:
    """The scenario's result and the controller that ran it."""
    captured: list[HoppingController] = []
    original = HoppingController.__init__

    def capture(self, *args, **kw):  # noqa: ANN001, ANN002, ANN003, ANN202
        original(self, *args, **kw)
        captured.append(self)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(HoppingController, "__init__", capture)
        result = run_scenario(Scenario.steady("stance push", hops, controller=settings,
                                              **kwargs), robot, progress=False)
    return result, captured[-1]


def _pushed(robot, settings: ControllerSettings, impulse: float, fraction: float,
            hops: int = 16) -> tuple[ScenarioResult, HoppingController]:
    push = Push(impulse=(impulse, 0.0), phase="stance", hop=8, fraction=fraction)
    return _run(robot, settings, hops, pushes=(push,))




@pytest.mark.parametrize(("name", "kwargs", "largest"), [
    ("nominal", {}, 0.05),
    ("ground k = 3e4 N/m", {"ground": GroundParameters.critically_damped(3e4)}, 0.05),
    ("noise and 2 ms delay", {"sensors": NOISE}, 1.2),
])
def test_watch_quiet_without_a_push(robot, name, kwargs, largest):
    """Unpushed, the balance moves far less than its tolerance: no detection.

    Measured over 30 hops: nominal and on the soft ground below 0.015 N s (the trapezoids
    of the sampled force); with the noise up to ~0.9 N s (the measured COG velocity's noise
    times the mass, averaged over 4 samples); the tolerance is 1.5 N s.
    """
    result, controller = _run(robot, WATCH, 30, **kwargs)
    assert result.completed, result.summary()
    watch = controller._stance_watch
    assert watch is not None
    assert watch.detections == {}, (name, watch.detections)
    assert max(watch.largest.values()) < largest, (name, watch.largest)


@pytest.mark.parametrize(("impulse", "fraction"), [(3.0, 0.35), (-3.0, 0.65)])
def test_watch_sees_the_pushed_stance_only(robot, impulse, fraction):
    """A 3 N s push moves the pushed stance's balance by 3 N s; no other stance fires."""
    _, controller = _pushed(robot, WATCH, impulse, fraction, hops=11)
    watch = controller._stance_watch
    assert set(watch.detections) == {8}, watch.detections
    assert watch.largest[8] == pytest.approx(3.0, abs=0.3)
    planned = controller.records[8].stance.duration
    assert 0.0 < watch.detections[8] - fraction * planned < 0.012  # during the push
    assert watch.replans.get(8, 0) >= 1
    # the next flight is the push's (not learnt by the foothold loop), its take-off and
    # at most the one after it watched closely
    recovery = controller._recovery
    assert 9 in recovery.disturbed
    assert 9 in recovery.watched_takeoffs, recovery.watched_takeoffs
    assert recovery.watched_takeoffs <= {9, 10}, recovery.watched_takeoffs


@pytest.mark.parametrize(("impulse", "fraction"), [(3.0, 0.05), (-3.0, 0.05), (3.0, 0.35),
                                                   (-3.0, 0.55), (3.0, 0.75), (-3.0, 0.65)])
def test_stance_push_recovered(robot, impulse, fraction):
    result, _ = _pushed(robot, WATCH, impulse, fraction)
    assert result.recovered(), result.summary()


def test_stance_push_missed_without_the_watch(robot):
    """-3 N s at 65 % of the stance: 4 hops to recover with the flight watch alone.

    Its steps ring (21, 1, 14, 5 mm): the flight after the stance takes off less than the
    flight watch's tolerance off its plan, and the foothold loop learns the pushed step.
    """
    off, _ = _pushed(robot, RECOVERY, -3.0, 0.65)
    assert not off.recovered(), off.summary()
    on, _ = _pushed(robot, WATCH, -3.0, 0.65)
    assert on.recovered(), on.summary()


def test_unpushed_run_unchanged_with_the_watch(robot):
    """No push: nothing is replanned, and the steps equal those without the watch.

    The stance's schedules expire every check period, so a compiled backend ends its steps
    there too: the runs agree to round-off (1e-9 m), not bit for bit.
    """
    base, _ = _run(robot, RECOVERY, 12)
    on, controller = _run(robot, WATCH, 12)
    a = np.array([h.step_length for h in base.experiment.hops])
    b = np.array([h.step_length for h in on.experiment.hops])
    np.testing.assert_allclose(b, a, rtol=0.0, atol=1e-9)
    assert controller._stance_watch.replans == {}


def test_watch_off_by_default_and_in_the_combined_profile():
    assert ControllerSettings().stance_watch is False
    assert robust_settings().stance_watch is False
    assert combined_settings().stance_watch is True
