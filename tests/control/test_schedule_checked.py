"""Schedules built of checked parts (CommandSchedule.of_checked) are the constructor's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinhop.control.interface import CommandSchedule, ReferenceTable, SinkageCompensation
from pinhop.errors import ConfigurationError

FIELDS = ("start", "table", "kp", "kd", "zmp_window", "sinkage", "expires_at")


def _table() -> ReferenceTable:
    q = np.linspace(0.0, 1.0, 12).reshape(4, 3)
    return ReferenceTable(0.3, 0.1, q, 2.0 * q, 3.0 * q)


def _gains(values) -> np.ndarray:
    gains = np.array(values, dtype=float)
    gains.flags.writeable = False
    return gains


@pytest.mark.parametrize(
    "extra",
    [{}, {"zmp_window": (-0.05, 0.15)}, {"expires_at": 1.25},
     {"zmp_window": (-0.05, 0.15), "sinkage": SinkageCompensation((0.4, 0.0), 0.3, 0.2),
      "expires_at": 0.6}],
)
def test_of_checked_builds_what_the_constructor_builds(extra):
    table, kp, kd = _table(), _gains([1.0, 2.0, 3.0]), _gains([0.1, 0.2, 0.3])
    built = CommandSchedule(0.3, table, kp, kd, **extra)
    trusted = CommandSchedule.of_checked(0.3, table, kp, kd, **extra)
    for name in FIELDS:
        a, b = getattr(built, name), getattr(trusted, name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
        else:
            assert a == b, name
    assert trusted.expired(trusted.expires_at) and not trusted.expired(0.29)
    with pytest.raises(AttributeError):
        trusted.start = 1.0  # immutable like any schedule


def test_the_controllers_schedules_pass_the_constructors_checks(robot_and_run):
    """Every schedule the controller handed out in a 3-hop run rebuilds unchanged."""
    schedules = robot_and_run
    assert len(schedules) >= 6
    for s in schedules:
        rebuilt = CommandSchedule(s.start, s.table, s.kp, s.kd, s.zmp_window, s.sinkage,
                                  s.expires_at)
        assert (rebuilt.start, rebuilt.zmp_window, rebuilt.expires_at) == (
            s.start, s.zmp_window, s.expires_at)
        assert type(s.start) is float and not math.isnan(s.expires_at)


@pytest.fixture(scope="module")
def robot_and_run():
    from native_support import require_native

    from pinhop.control.hopping import HoppingController
    from pinhop.experiments.paper import steady_state_config
    from pinhop.model.robot import load_robot
    from pinhop.sim.simulator import Simulator

    require_native()
    robot = load_robot()
    config = steady_state_config(3)
    controller = HoppingController(robot, list(config.hops), config.controller)
    seen = []
    inner = controller.schedule

    def schedule(observation):
        out = inner(observation)
        if not seen or seen[-1] is not out:
            seen.append(out)
        return out

    controller.schedule = schedule  # type: ignore[method-assign]
    q0, v0 = controller.initial_state()
    result = Simulator(robot, progress=False).run(controller, q0, v0, 1.2)
    assert result.failure is None or controller.done
    return seen


def test_a_bad_window_is_still_refused_by_the_constructor():
    with pytest.raises(ConfigurationError, match="zmp_window"):
        CommandSchedule(0.0, _table(), _gains([1, 1, 1]), _gains([1, 1, 1]), (0.1, 0.2))
