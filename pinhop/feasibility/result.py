"""The result of an evaluation: its status, binding constraint, margins and key figures."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinhop.feasibility.constraints import CONSTRAINTS

#: The plan's key figures stored with each evaluation (NaN when not planned).
FIGURE_COLUMNS: tuple[str, ...] = (
    "T_fl",  # flight time, eq. (12) [s]
    "T_st",  # stance time before the flight, eq. (28) [s]
    "mu_G",  # angular momentum about the COG in flight [kg m^2/s]
    "theta3dot_td",  # touch-down body rate [rad/s]
    "hop_height",  # COG rise, eq. (14) [m]
    "foot_apex",  # highest planned foot height above the take-off foot [m]
    "flight_passes",  # theta3dot_td iterations
    "impact_px",  # ground percussion at touch-down, X [N s]
    "impact_py",  # ground percussion at touch-down, Y [N s] (> 0: pushes)
    "impact_friction_ratio",  # |P_x| / P_y at touch-down [-]
    "peak_torque_ankle",  # [N m]
    "peak_torque_knee",
    "peak_torque_hip",
    "peak_speed_knee",  # [rad/s]
    "peak_speed_hip",
    "zmp_min",  # ZMP range in the stance, ahead of the ankle [m]
    "zmp_max",
    "friction_peak",  # largest |R_x| / R_y in the stance [-]
)

STATUS_FEASIBLE, STATUS_INFEASIBLE, STATUS_FAILED = "feasible", "infeasible", "planning_failed"

_MARGINS = tuple(f"margin_{name}" for name in CONSTRAINTS)



@dataclass(frozen=True)
class Binding:
    """The binding constraint of an evaluation: where and when, by how much.

    Attributes:
        constraint: Constraint name (see :mod:`pinhop.feasibility.constraints`), or
            ``"planning"`` when the planner could not plan the hop.
        phase: "stance" (before the flight), "flight" or "impact" (at touch-down).
        time: Hop time of the (first) violation or of the tightest sample [s]: -T_st..0 is
            the stance before take-off, 0..T_fl the flight.
        margin: Its normalised margin (negative: violated).
    """

    constraint: str
    phase: str
    time: float
    margin: float


@dataclass(frozen=True)
class Evaluation:
    """The result of one evaluation.

    Attributes:
        feasible: Every constraint holds at every sample.
        status: "feasible", "infeasible" or "planning_failed".
        binding: For an infeasible hop the first violated constraint along the hop; for a
            feasible one the tightest; for a planning failure "planning" (or "flight_time").
        margins: Normalised margin of each constraint (NaN where not evaluated).
        figures: The plan's key figures (:data:`FIGURE_COLUMNS`).
        cause: The planner's message for a planning failure, else "".
    """

    feasible: bool
    status: str
    binding: Binding
    margins: dict[str, float]
    figures: dict[str, float]
    cause: str = ""

    @property
    def violations(self) -> dict[str, float]:
        """The violated constraints and their margins, worst first."""
        bad = {k: v for k, v in self.margins.items() if v < 0.0}
        return dict(sorted(bad.items(), key=lambda kv: kv[1]))

    def line(self) -> str:
        """One line: what binds, by how much, where and when."""
        b = self.binding
        if self.status == STATUS_FAILED:
            return f"the hop cannot be planned ({b.constraint}): {self.cause}"
        when = f"t = {b.time:+.4f} s" if math.isfinite(b.time) else "t = ?"
        if self.feasible:
            return (
                f"feasible; tightest {b.constraint} (margin {b.margin:.3f}) in the {b.phase} "
                f"at {when}"
            )
        others = [k for k in self.violations if k != b.constraint]
        also = f"; also violated: {', '.join(others)}" if others else ""
        return (
            f"infeasible: {b.constraint} violated by {-b.margin:.3g} (normalised margin "
            f"{b.margin:.3g}) in the {b.phase} at hop {when}{also}"
        )

    @classmethod
    def from_row(cls, row: dict[str, Any]) -> Evaluation:
        """The evaluation stored in one table row (a mapping of column -> value)."""
        return cls(
            feasible=bool(row["feasible"]),
            status=str(row["status"]),
            binding=Binding(
                str(row["binding"]), str(row["binding_phase"]), float(row["binding_time"]),
                float(row["binding_margin"]),
            ),
            margins={name: float(row[f"margin_{name}"]) for name in CONSTRAINTS},
            figures={name: float(row[name]) for name in FIGURE_COLUMNS},
            cause=str(row["cause"]),
        )


def failed_evaluation(constraint: str, phase: str, cause: str) -> Evaluation:
    """The evaluation of a hop that could not be planned (no margins, no figures)."""
    nan = math.nan
    return Evaluation(
        feasible=False,
        status=STATUS_FAILED,
        binding=Binding(constraint, phase, nan, nan),
        margins={name: nan for name in CONSTRAINTS},
        figures={name: nan for name in FIGURE_COLUMNS},
        cause=cause,
    )


@dataclass
class Outcome:
    """The result columns of a batch while they are filled (see :mod:`.table`)."""

    margins: np.ndarray  # (K, n)
    figures: dict[str, np.ndarray]
    status: np.ndarray
    binding: np.ndarray
    phase: np.ndarray
    btime: np.ndarray
    bmargin: np.ndarray
    cause: np.ndarray

    @classmethod
    def empty(cls, n: int) -> Outcome:
        """A batch of ``n`` rows, all planning failures until evaluated."""
        return cls(
            margins=np.full((len(CONSTRAINTS), n), np.nan),
            figures={name: np.full(n, np.nan) for name in FIGURE_COLUMNS},
            status=np.full(n, STATUS_FAILED, dtype=object),
            binding=np.full(n, "planning", dtype=object),
            phase=np.full(n, "flight", dtype=object),
            btime=np.full(n, np.nan),
            bmargin=np.full(n, np.nan),
            cause=np.full(n, "", dtype=object),
        )

    def columns(self, own: np.ndarray, ok: np.ndarray) -> dict[str, np.ndarray]:
        """The result columns; ``own`` < 0 marks the rows that were not planned."""
        n = own.size
        margins, bmargin = self.margins, self.bmargin
        min_margin = np.full(n, np.nan)
        if ok.size:
            min_margin[ok] = np.nanmin(margins[:, ok], axis=0)
        failed = np.flatnonzero(own < 0)
        min_margin[failed] = np.where(np.isnan(bmargin[failed]), -np.inf, bmargin[failed])
        out: dict[str, np.ndarray] = {
            "feasible": self.status == STATUS_FEASIBLE,
            "status": self.status.astype(str),
            "binding": self.binding.astype(str),
            "binding_phase": self.phase.astype(str),
            "binding_time": self.btime,
            "binding_margin": bmargin,
            "min_margin": min_margin,
            "cause": self.cause.astype(str),
        }
        for k, name in enumerate(_MARGINS):
            out[name] = margins[k]
        out.update(self.figures)
        return out


__all__ = [
    "FIGURE_COLUMNS",
    "STATUS_FAILED",
    "STATUS_FEASIBLE",
    "STATUS_INFEASIBLE",
    "Binding",
    "Evaluation",
    "Outcome",
    "failed_evaluation",
]
