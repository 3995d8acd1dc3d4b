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
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from pinhop.control.hopping import ControllerSettings, HoppingController
from pinhop.control.interface import Controller
from pinhop.errors import ConfigurationError
from pinhop.experiments.footholds import (
    HopSchedule,
    ScheduleSettings,
    schedule_hops,
)
from pinhop.experiments.paper import (
    ExperimentConfig,
    ExperimentResult,
    HopMetrics,
    body_angles,
    measure_hops,
    planned_arrays,
)
from pinhop.model.robot import Robot, load_robot
from pinhop.planning.flight import HopObjective
from pinhop.planning.sequence import HopSpec
from pinhop.sim.log import SimulationLog
from pinhop.sim.simulator import Simulator, event_driven
from pinhop.sim.surfaces import GAP_DEPTH, Surface, SurfaceTerrain

#: Folder of the built-in course files.
COURSES_DIR = Path(__file__).resolve().parent.parent / "data" / "courses"

#: Stance rows loaded above this fraction of the weight are checked for support [-].
SUPPORT_LOAD = 0.2
#: How far the ZMP may pass the supported part of the foot before the foot tips [m] (the
#: simulator's own ZMP tolerance).
SUPPORT_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Course:
    """A terrain to cross.

    Attributes:
        name: Short name.
        terrain: The surfaces and gaps.
        goal_x: Cross to this abscissa [m].
        velocity: Nominal forward speed [m/s].
        start_x: Ankle at the first take-off [m] (None: chosen on the first surface).
        footholds: Explicit foothold abscissae, the start first [m] (None: chosen).
    """

    name: str
    terrain: SurfaceTerrain
    goal_x: float
    velocity: float = 1.0
    start_x: float | None = None
    footholds: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        """Reject bad numbers."""
        for attr in ("goal_x", "velocity"):
            value = getattr(self, attr)
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise ConfigurationError(f"course '{self.name}': {attr} must be a finite number")
        if self.velocity <= 0:
            raise ConfigurationError(f"course '{self.name}': velocity must be > 0 m/s")

    def to_toml(self) -> str:
        """The course as a TOML file's text (what :func:`load_course` reads)."""
        lines = [f'name = "{self.name}"', f"goal_x = {self.goal_x!r}",
                 f"velocity = {self.velocity!r}"]
        if self.start_x is not None:
            lines.append(f"start_x = {self.start_x!r}")
        if self.footholds is not None:
            lines.append("footholds = [" + ", ".join(repr(x) for x in self.footholds) + "]")
        if self.terrain.gap_depth != GAP_DEPTH:
            lines.append(f"gap_depth = {self.terrain.gap_depth!r}")
        for s in self.terrain.surfaces:
            lines += ["", "[[surface]]"]
            if s.name:
                lines.append(f'name = "{s.name}"')
            lines += [f"from = {s.x0!r}", f"to = {s.x1!r}"]
            if s.y0 == s.y1:
                lines.append(f"height = {s.y0!r}")
            else:
                lines.append(f"height = [{s.y0!r}, {s.y1!r}]")
        return "\n".join(lines) + "\n"


def _number(source: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigurationError(f"{source}: {key} must be a finite number, got {value!r}")
    return float(value)


_TOP_KEYS = {"name", "goal_x", "velocity", "start_x", "footholds", "gap_depth", "surface"}
_SURFACE_KEYS = {"from", "to", "height", "name"}


def parse_course(data: dict[str, Any], source: str = "course") -> Course:
    """A :class:`Course` from the parsed TOML table ``data`` (errors name ``source``)."""
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ConfigurationError(f"{source}: unknown key(s) {', '.join(unknown)}")
    for key in ("goal_x", "surface"):
        if key not in data:
            raise ConfigurationError(f"{source}: missing '{key}'")
    surfaces = []
    if not isinstance(data["surface"], list):
        raise ConfigurationError(f"{source}: 'surface' must be an array of tables [[surface]]")
    for k, item in enumerate(data["surface"]):
        where = f"{source}: surface {k}"
        if not isinstance(item, dict):
            raise ConfigurationError(f"{where} must be a table")
        bad = sorted(set(item) - _SURFACE_KEYS)
        if bad:
            raise ConfigurationError(f"{where}: unknown key(s) {', '.join(bad)}")
        for key in ("from", "to", "height"):
            if key not in item:
                raise ConfigurationError(f"{where}: missing '{key}'")
        height = item["height"]
        if isinstance(height, list):
            if len(height) != 2:
                raise ConfigurationError(f"{where}: height must be a number or [start, end]")
            y0, y1 = (_number(where, "height", h) for h in height)
        else:
            y0 = y1 = _number(where, "height", height)
        surfaces.append(Surface(
            _number(where, "from", item["from"]), _number(where, "to", item["to"]), y0, y1,
            str(item.get("name", "")),
        ))
    terrain = SurfaceTerrain(
        surfaces, _number(source, "gap_depth", data.get("gap_depth", GAP_DEPTH))
    )
    footholds = data.get("footholds")
    if footholds is not None:
        if not isinstance(footholds, list):
            raise ConfigurationError(f"{source}: footholds must be an array of x [m]")
        footholds = tuple(_number(source, "footholds", x) for x in footholds)
    start = data.get("start_x")
    return Course(
        name=str(data.get("name", Path(source).stem)),
        terrain=terrain,
        goal_x=_number(source, "goal_x", data["goal_x"]),
        velocity=_number(source, "velocity", data.get("velocity", 1.0)),
        start_x=None if start is None else _number(source, "start_x", start),
        footholds=footholds,
    )


def load_course(path: str | Path) -> Course:
    """Read a course file (a built-in name such as ``"stairs_up"`` works too)."""
    p = Path(path)
    if not p.exists() and (COURSES_DIR / f"{path}.toml").exists():
        p = COURSES_DIR / f"{path}.toml"
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigurationError(f"course file {path}: cannot read it: {exc}") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"course file {path}: not valid TOML: {exc}") from exc
    return parse_course(data, str(path))


def builtin_courses() -> dict[str, Path]:
    """The built-in course files by name."""
    return {p.stem: p for p in sorted(COURSES_DIR.glob("*.toml"))}


# -- generators ------------------------------------------------------------------------------


def stairs(steps: int = 5, rise: float = 0.05, tread: float = 0.4, name: str = "") -> Course:
    """Flat ground, ``steps`` treads of ``rise`` each (negative: down), flat ground."""
    first = 1.0
    surfaces = [Surface(-0.5, first, 0.0, 0.0, "start")]
    for k in range(steps):
        h = rise * (k + 1)
        surfaces.append(Surface(first + tread * k, first + tread * (k + 1), h, h, f"tread {k + 1}"))
    end = first + tread * steps
    top = rise * steps
    surfaces.append(Surface(end, end + 1.5, top, top, "landing"))
    return Course(name or ("stairs_up" if rise > 0 else "stairs_down"), SurfaceTerrain(surfaces),
                  goal_x=end + 0.8, start_x=0.0)


def ramp(angle_deg: float = 10.0, length: float = 1.6, name: str = "ramp") -> Course:
    """Flat, a ramp up at ``angle_deg``, a flat top, a ramp down, flat."""
    rise = length * math.tan(math.radians(angle_deg))
    a = 0.8
    surfaces = [
        Surface(-0.5, a, 0.0, 0.0, "start"),
        Surface(a, a + length, 0.0, rise, "up"),
        Surface(a + length, a + length + 0.8, rise, rise, "top"),
        Surface(a + length + 0.8, a + 2 * length + 0.8, rise, 0.0, "down"),
        Surface(a + 2 * length + 0.8, a + 2 * length + 2.5, 0.0, 0.0, "end"),
    ]
    return Course(name, SurfaceTerrain(surfaces), goal_x=a + 2 * length + 1.6, start_x=0.0)


def stepping_stones(
    centres: list[float], heights: list[float], width: float = 0.26, name: str = "stones",
    velocity: float = 1.0,
) -> Course:
    """A start platform, then stones of ``width`` centred at ``centres`` with gaps."""
    surfaces = [Surface(-0.6, 0.11, 0.0, 0.0, "start")]
    for k, (c, h) in enumerate(zip(centres, heights, strict=True)):
        surfaces.append(Surface(c - 0.5 * width, c + 0.5 * width, h, h, f"stone {k + 1}"))
    # the start foothold: heel 0.05 and toe 0.15 on the platform, centred in its last 0.22 m
    # the goal: onto the last stone (its first foothold with the heel on it)
    return Course(name, SurfaceTerrain(surfaces), goal_x=surfaces[-1].x0 + 0.06, start_x=-0.05,
                  velocity=velocity)


def random_stones(
    seed: int,
    hops: int = 15,
    step_range: tuple[float, float] = (0.3, 0.5),
    height_range: tuple[float, float] = (-0.05, 0.05),
    min_gap: float = 0.1,
    width_range: tuple[float, float] = (0.24, 0.28),
) -> Course:
    """A seeded random stepping-stone course of ``hops`` hops.

    Stone k + 1's centre is stone k's plus a step length drawn uniformly from
    ``step_range``, its height stone k's plus a drawn delta, its width from ``width_range``;
    a step is redrawn until the gap between the stones is at least ``min_gap``.
    """
    rng = np.random.default_rng(seed)
    centres, heights, widths = [0.0], [0.0], [0.22]
    for _ in range(hops):
        while True:
            lam = float(rng.uniform(*step_range))
            w = float(rng.uniform(*width_range))
            if lam - 0.5 * (w + widths[-1]) >= min_gap:
                break
        centres.append(centres[-1] + lam)
        heights.append(heights[-1] + float(rng.uniform(*height_range)))
        widths.append(w)
    surfaces = [Surface(-0.6, 0.11, 0.0, 0.0, "start")]
    for k in range(1, hops + 1):
        c, h, w = centres[k], heights[k], widths[k]
        surfaces.append(Surface(c - 0.5 * w, c + 0.5 * w, h, h, f"stone {k}"))
    return Course(f"random_stones_{seed}", SurfaceTerrain(surfaces),
                  goal_x=surfaces[-1].x0 + 0.06, start_x=-0.05)


# -- running ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class HopReport:
    """One hop of a course run. SI units, radians.

    Attributes:
        index: Hop k (flight from foothold k to k + 1).
        chosen: The chosen foothold k + 1 (x, y) [m].
        actual: Where the foot touched down (x, y) [m] (NaN when it did not).
        error: actual - chosen (x, y) [m].
        velocity: Mean forward COG velocity over the flight [m/s].
        velocity_planned: nu_k [m/s].
        theta3_touchdown: Body angle at touch-down [rad].
        theta3_planned: The plan's [rad].
        edge_margin: Distance of toe and heel to the edges of the surface landed on [m]
            (negative: overhanging; -inf: in a gap).
        zmp_margin: Smallest distance of the ZMP to the supported part of the foot in the
            stance after the touch-down [m] (NaN after the last hop).
        feasibility_margin: The schedule's normalised feasibility margin of the hop.
        binding: Its binding constraint.
    """

    index: int
    chosen: tuple[float, float]
    actual: tuple[float, float]
    error: tuple[float, float]
    velocity: float
    velocity_planned: float
    theta3_touchdown: float
    theta3_planned: float
    edge_margin: float
    zmp_margin: float
    feasibility_margin: float
    binding: str


@dataclass(frozen=True)
class CourseResult(ExperimentResult):
    """A course run: the experiment's result plus the course report.

    Attributes:
        course: The course.
        schedule: The hops chosen before the run.
        controller_name: "pinhop" or the baseline's name.
        report: One :class:`HopReport` per hop.
        completed: Every hop landed on its stone and the robot stood every stance.
        reason: Why not ("" when completed).
    """

    course: Course | None = None
    schedule: HopSchedule | None = None
    controller_name: str = "pinhop"
    report: tuple[HopReport, ...] = ()
    completed: bool = False
    reason: str = ""

    @property
    def ok(self) -> bool:
        """True when the course was completed."""
        return self.completed

    @cached_property
    def log_arrays(self) -> dict[str, np.ndarray]:
        """The log's arrays with theta3 and pinhop's planned overlays.

        A baseline has no plan: its overlays are NaN.
        """
        if self.controller_name == "pinhop":
            return super().log_arrays
        arrays = self.log.to_arrays()
        arrays["theta3"] = body_angles(self.log.q)
        arrays.update(planned_arrays(self.log, ()))
        return arrays

    @property
    def chosen_footholds(self) -> np.ndarray:
        """Footholds chosen before the run, the start first, (K + 1, 2) [m]."""
        assert self.schedule is not None
        return np.array(self.schedule.footholds, dtype=float)

    def placement_errors(self) -> np.ndarray:
        """|actual - chosen| along x of every landed hop [m]."""
        return np.array([abs(r.error[0]) for r in self.report if math.isfinite(r.error[0])])

    def summary(self) -> dict:
        """The experiment's summary plus the course: footholds, per-hop report, outcome."""
        out = super().summary()
        assert self.course is not None and self.schedule is not None
        errors = self.placement_errors()
        out["completed"] = self.completed
        out["course"] = {
            "name": self.course.name,
            "controller": self.controller_name,
            "completed": self.completed,
            "reason": self.reason,
            "goal_x": self.course.goal_x,
            "surfaces": self.course.terrain.stones(),
            "gap_floor": self.course.terrain.floor,
            "footholds": [list(f) for f in self.schedule.footholds],
            "notes": list(self.schedule.notes),
            "mean_abs_error_x": float(np.mean(errors)) if errors.size else None,
            "worst_error_x": float(np.max(errors)) if errors.size else None,
            "hops": [_json(dataclasses.asdict(r)) for r in self.report],
        }
        return out

    def table(self) -> str:
        """Per-hop course table (mm and degrees at this edge) and the outcome."""
        lines = [
            f"{'hop':>3} {'chosen x [m]':>12} {'err x [mm]':>10} {'err y [mm]':>10} "
            f"{'v [m/s]':>8} {'v plan':>7} {'th3 td [deg]':>12} {'plan':>7} "
            f"{'edge [mm]':>9} {'ZMP [mm]':>8} {'feas':>6} {'binding':>18}"
        ]
        for r in self.report:
            lines.append(
                f"{r.index:3d} {r.chosen[0]:12.4f} {1e3 * r.error[0]:10.2f} "
                f"{1e3 * r.error[1]:10.2f} {r.velocity:8.4f} {r.velocity_planned:7.3f} "
                f"{math.degrees(r.theta3_touchdown):12.3f} {math.degrees(r.theta3_planned):7.2f} "
                f"{1e3 * r.edge_margin:9.1f} {1e3 * r.zmp_margin:8.1f} "
                f"{r.feasibility_margin:6.3f} {r.binding:>18}"
            )
        assert self.schedule is not None
        for note in self.schedule.notes:
            lines.append(f"adapted: {note}")
        errors = self.placement_errors()
        if errors.size:
            lines.append(
                f"foot placement |error x|: mean {1e3 * errors.mean():.2f} mm, worst "
                f"{1e3 * errors.max():.2f} mm over {errors.size} hops"
            )
        lines.append("completed" if self.completed else f"NOT completed: {self.reason}")
        return "\n".join(lines)


def _json(row: dict) -> dict:
    out = {}
    for k, v in row.items():
        if isinstance(v, tuple):
            v = [None if isinstance(x, float) and not math.isfinite(x) else x for x in v]
        elif isinstance(v, float) and not math.isfinite(v):
            v = None
        out[k] = v
    return out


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


def support_check(
    robot: Robot, terrain: SurfaceTerrain, log: SimulationLog
) -> tuple[float | None, str, np.ndarray]:
    """The first loaded stance row whose ZMP leaves the part of the foot the ground carries.

    Returns:
        (time of the tip or None, message, per-row margin [m]: NaN where not checked).
    """
    toe, heel = robot.params.toe_length, robot.params.heel_length
    weight = robot.params.total_mass * robot.params.gravity
    rows = (log.phase == 1) & log.zmp_valid & (log.grf[:, 1] > SUPPORT_LOAD * weight)
    margin = np.full(len(log.t), np.nan)
    zmp = np.full(len(log.t), np.nan)
    for i in np.nonzero(rows)[0]:
        x = float(log.foot[i, 0])
        # the ZMP along the ground: the ankle torque over the normal force (the log's is
        # over R_y, which differs from it on a slope)
        slope = terrain.slope(x)
        f_n = (log.grf[i, 1] - slope * log.grf[i, 0]) / math.hypot(1.0, slope)
        zmp[i] = float(log.zmp[i]) * float(log.grf[i, 1]) / f_n
        behind, ahead = terrain.support(x, toe, heel)
        margin[i] = min(zmp[i] + behind, ahead - zmp[i])
    bad = np.nonzero(margin < -SUPPORT_TOLERANCE)[0]
    if bad.size == 0:
        return None, "", margin
    i = int(bad[0])
    x = float(log.foot[i, 0])
    behind, ahead = terrain.support(x, toe, heel)
    return float(log.t[i]), (
        f"the foot tipped at t = {log.t[i]:.3f} s: ankle at x = {x:.3f} m, the ground carries "
        f"{behind * 1e3:.0f} mm behind and {ahead * 1e3:.0f} mm ahead of it, the ZMP is "
        f"{zmp[i] * 1e3:+.1f} mm"
    ), margin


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


def _report(
    robot: Robot,
    course: Course,
    schedule: HopSchedule,
    log: SimulationLog,
    records: tuple,
    hops: tuple[HopMetrics, ...],
) -> tuple[tuple[HopReport, ...], bool, str]:
    terrain = course.terrain
    toe, heel = robot.params.toe_length, robot.params.heel_length
    tip_time, tip_reason, margin = support_check(robot, terrain, log)
    out = []
    reason = ""
    n = len(schedule.hops)
    theta3 = body_angles(log.q)
    for k in range(n):
        chosen = schedule.footholds[k + 1]
        record = records[k] if k < len(records) else None
        if record is None or record.foothold is None or record.touchdown_time is None:
            if not reason:
                reason = f"hop {k} did not land"
            break
        flight = (log.t >= record.takeoff_time) & (log.t <= record.touchdown_time) & (
            log.phase == 0)
        td_row = min(int(np.searchsorted(log.t, record.touchdown_time)), len(log.t) - 1)
        velocity = float(np.mean(log.vcom[flight, 0])) if flight.any() else math.nan
        actual = record.foothold
        edge = -math.inf
        surface = terrain.surface_at(actual[0])
        if surface is not None:
            s = terrain.surfaces[surface]
            edge = min(actual[0] - heel - s.x0, s.x1 - toe - actual[0])
        t_next = records[k + 1].takeoff_time if k + 1 < len(records) else log.t[-1]
        rows = (log.t >= record.touchdown_time) & (log.t <= t_next) & np.isfinite(margin)
        zmp = float(np.min(margin[rows])) if rows.any() and k + 1 < n else math.nan
        e = schedule.evaluations[k]
        out.append(HopReport(
            index=k, chosen=chosen, actual=actual,
            error=(actual[0] - chosen[0], actual[1] - chosen[1]),
            velocity=velocity, velocity_planned=schedule.hops[k].objective.velocity,
            theta3_touchdown=float(theta3[td_row]),
            theta3_planned=schedule.hops[k].touchdown.theta3,
            edge_margin=edge, zmp_margin=zmp, feasibility_margin=e.binding.margin,
            binding=e.binding.constraint,
        ))
        if not reason and surface is None:
            reason = f"hop {k} landed in a gap at x = {actual[0]:.3f} m"
        elif not reason and edge < 0:
            reason = (f"hop {k} landed with the foot {-edge * 1e3:.1f} mm over the edge of "
                      f"{terrain.surfaces[surface].label}")
    if not reason and tip_time is not None:
        reason = tip_reason
    completed = not reason and len(out) == n
    return tuple(out), completed, reason


__all__ = [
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
]
