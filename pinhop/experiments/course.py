"""Courses: a terrain, a goal and a speed, from a TOML file or the Python API, run and measured.

A course file (the built-in ones are in ``pinhop/data/courses/``)::

    name = "stepping_stones"
    goal_x = 2.4          # cross to here [m]
    velocity = 1.0        # nominal forward speed [m/s]
    start_x = 0.0         # optional: the ankle at the first take-off [m]
    footholds = [...]     # optional: explicit foothold abscissae, the start first [m]
    gap_depth = 0.5       # optional: how deep the gaps are [m]

    [[surface]]           # flat: one height
    from = -0.5
    to = 0.3
    height = 0.0

    [[surface]]           # sloped: the heights at both ends
    from = 0.3
    to = 1.2
    height = [0.0, 0.158]

Surfaces are given by increasing x; where one ends before the next begins there is a gap.
:func:`run_course` chooses the hops (:func:`pinhop.experiments.footholds.schedule_hops`)
before the robot moves, runs them closed loop with each hop aimed from the foothold the
foot actually found at the next chosen foothold, and reports per hop the foot placement
error, velocity tracking, theta3 at touch-down, the support margins, and whether the
course was completed and why not (:class:`CourseResult`).

The parts live in their own modules, all re-exported here: the course and its files
(:mod:`~pinhop.experiments.course_files`), the generators
(:mod:`~pinhop.experiments.course_generators`) and the result with its per-hop report
(:mod:`~pinhop.experiments.course_report`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from pinhop.control.hopping import ControllerSettings, HoppingController
from pinhop.control.interface import Controller
from pinhop.experiments.course_files import _SURFACE_KEYS as _SURFACE_KEYS
from pinhop.experiments.course_files import _TOP_KEYS as _TOP_KEYS
from pinhop.experiments.course_files import (
    COURSES_DIR,
    Course,
    builtin_courses,
    load_course,
    parse_course,
)
from pinhop.experiments.course_files import _number as _number
from pinhop.experiments.course_generators import (
    ramp,
    random_stones,
    stairs,
    stepping_stones,
)
from pinhop.experiments.course_report import (
    SUPPORT_LOAD,
    SUPPORT_TOLERANCE,
    CourseResult,
    HopReport,
    support_check,
)
from pinhop.experiments.course_report import _json as _json
from pinhop.experiments.course_report import _report as _report
from pinhop.experiments.footholds import (
    HopSchedule,
    ScheduleSettings,
    schedule_hops,
)
from pinhop.experiments.paper import ExperimentConfig, measure_hops
from pinhop.model.robot import Robot, load_robot
from pinhop.planning.flight import HopObjective
from pinhop.planning.sequence import HopSpec
from pinhop.sim.simulator import Simulator, event_driven

#: A baseline's factory: (robot, schedule) -> a controller with ``initial_state()``,
#: ``records`` (takeoff_time, touchdown_time, foothold) and ``done``
#: (e.g. :func:`pinhop.control.raibert.raibert_for_schedule`).
ControllerFactory = Callable[[Robot, HopSchedule], Controller]


def aimed_source(
    schedule: HopSchedule, controller_ref: list[HoppingController]
) -> Callable[[int], HopSpec | None]:
    """Hop k aimed from the foothold the foot actually found at chosen foothold k + 1."""

    def source(k: int) -> HopSpec | None:
        if k >= len(schedule.hops):
            return None
        spec = schedule.hops[k]
        records = controller_ref[0].records if controller_ref else []
        if k == 0 or len(records) < k or records[k - 1].foothold is None:
            return spec
        foot = records[k - 1].foothold
        target = schedule.footholds[k + 1]
        o = spec.objective
        aimed = HopObjective(o.velocity, target[0] - foot[0], target[1] - foot[1])
        return dataclasses.replace(spec, objective=aimed)

    return source

def run_course(
    course: Course,
    robot: Robot | None = None,
    settings: ScheduleSettings | None = None,
    controller: ControllerSettings | None = None,
    baseline: ControllerFactory | None = None,
    progress: bool | None = False,
    schedule: HopSchedule | None = None,
) -> CourseResult:
    """Choose the hops (refusing before the run), run them and report.

    Args:
        course: The course.
        robot: The robot (default :func:`load_robot`).
        settings: How the hops are chosen.
        controller: pinhop's controller settings.
        baseline: Run this controller instead of pinhop's (e.g.
            :func:`pinhop.control.raibert.raibert_for_schedule`), on the same footholds.
        progress: Progress bar.
        schedule: Use these hops instead of choosing them.

    Raises:
        CourseInfeasibleError: No sequence of feasible hops crosses the course.
    """
    robot = robot if robot is not None else load_robot()
    if schedule is None:
        schedule = schedule_hops(
            robot, course.terrain, course.goal_x, course.velocity, course.start_x,
            course.footholds, settings,
        )
    ctrl_settings = controller if controller is not None else ControllerSettings()
    start = schedule.footholds[0]
    ref: list[HoppingController] = []
    name = "pinhop"
    if baseline is None:
        ctrl: Any = HoppingController(
            robot, aimed_source(schedule, ref), ctrl_settings, takeoff_foot=start
        )
        ref.append(ctrl)
    else:
        ctrl = baseline(robot, schedule)
        name = getattr(ctrl, "name", type(ctrl).__name__)
    q0, v0 = ctrl.initial_state()
    sim = Simulator(robot, terrain=course.terrain, progress=progress)
    config = ExperimentConfig(name=course.name, hops=schedule.hops, controller=ctrl_settings,
                              terrain=course.terrain)
    estimate = sum(h.objective.step_length / h.objective.velocity for h in schedule.hops)

    @event_driven
    def stop(observation: object, events: object) -> float | bool:
        records = ctrl.records
        record = records[-1] if records else None
        if ctrl.done and record is not None and record.touchdown_time is not None:
            return record.touchdown_time + 0.02
        return False

    # a hop re-aimed mid-run that the guard refuses raises ConstraintViolationError here
    result = sim.run(ctrl, q0, v0, 3.0 * estimate + 1.0, stop=stop)
    records = tuple(ctrl.records)
    hops = measure_hops(robot, result.log, records, config.friction) if baseline is None else ()
    report, completed, reason = _report(robot, course, schedule, result.log, records, hops)
    if result.failure is not None and completed:
        completed, reason = False, f"{result.failure.kind}: {result.failure.reason}"
    return CourseResult(
        config=config, robot=robot, simulation=result, records=records, hops=hops,
        course=course, schedule=schedule, controller_name=name, report=report,
        completed=completed, reason=reason,
    )


__all__ = [
    "COURSES_DIR",
    "SUPPORT_LOAD",
    "SUPPORT_TOLERANCE",
    "ControllerFactory",
    "Course",
    "CourseResult",
    "HopReport",
    "builtin_courses",
    "load_course",
    "parse_course",
    "ramp",
    "random_stones",
    "run_course",
    "stairs",
    "stepping_stones",
    "support_check",
    "aimed_source",
]
