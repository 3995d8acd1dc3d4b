"""A course run's result and its per-hop report: placement, tracking and support.

Part of :mod:`pinhop.experiments.course`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from pinhop.experiments.course_files import Course
from pinhop.experiments.footholds import HopSchedule
from pinhop.experiments.paper import (
    ExperimentResult,
    HopMetrics,
    body_angles,
    planned_arrays,
)
from pinhop.model.robot import Robot
from pinhop.sim.log import SimulationLog
from pinhop.sim.surfaces import SurfaceTerrain

#: Stance rows loaded above this fraction of the weight are checked for support [-].
SUPPORT_LOAD = 0.2
#: How far the ZMP may pass the supported part of the foot before the foot tips [m] (the
#: simulator's own ZMP tolerance).
SUPPORT_TOLERANCE = 1e-3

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

