"""The outcome of a closed-loop run: :class:`ExperimentResult` (log, per-hop metrics, summary)."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from pinhop.control.hopping import HopRecord
from pinhop.errors import ConfigurationError
from pinhop.experiments.config import ExperimentConfig
from pinhop.experiments.metrics import HopMetrics
from pinhop.experiments.overlays import planned_arrays
from pinhop.experiments.streaming import StreamingNpzWriter, body_angles
from pinhop.model.robot import Robot
from pinhop.sim.log import SimulationLog
from pinhop.sim.simulator import SimulationResult


@dataclass(frozen=True)
class ExperimentResult:
    """A finished (or failed) run with its per-hop measurements.

    Attributes:
        config: What was run.
        robot: The robot simulated.
        simulation: The simulator's result (log, failure, timing).
        records: The controller's per-hop plans and touch-down measurements.
        hops: Measured metrics, one per completed flight (a :class:`HopTable`).
        stopped: Why the run was stopped before its end from outside (e.g. "SIGINT"), None
            when it was not.
        log_writer: The writer the full log was streamed to (see :func:`run_experiment`);
            then :attr:`log` holds every ``log.meta["decimation"]``-th row only.
        after_end: A contact criterion (slip, tip) violated in the hold after the last
            touch-down, which does not fail the run (no step was planned there).
    """

    config: ExperimentConfig
    robot: Robot
    simulation: SimulationResult
    records: tuple[HopRecord, ...]
    hops: Sequence[HopMetrics]
    stopped: str | None = None
    log_writer: StreamingNpzWriter | None = field(default=None, repr=False, compare=False)
    after_end: str | None = None
    kept_arrays: dict[str, np.ndarray] | None = field(default=None, repr=False, compare=False)

    @property
    def log(self) -> SimulationLog:
        """The simulation log."""
        return self.simulation.log

    @cached_property
    def log_arrays(self) -> dict[str, np.ndarray]:
        """The log's arrays plus ``theta3`` and the planned overlays, computed once.

        The overlays are those of :func:`planned_arrays`, of the log's length.
        """
        arrays = self.log.to_arrays()
        if self.kept_arrays is not None:  # a streamed run: computed with the full records
            arrays.update(self.kept_arrays)
            return arrays
        arrays["theta3"] = body_angles(self.log.q)
        arrays.update(planned_arrays(self.log, self.records))
        return arrays

    @property
    def ok(self) -> bool:
        """True when the run completed every hop without failure and was not stopped."""
        return (
            self.simulation.failure is None
            and self.stopped is None
            and len(self.hops) == len(self.config.hops)
        )

    def write_log(self, path: str | Path) -> Path:
        """Write ``log.npz`` (every row, theta3 and the planned overlays) atomically.

        A streamed run's writer assembles the file from its spills (memory: one block); else
        the in-memory :attr:`log_arrays` are written.
        """
        from pinhop.atomic import write_npz_atomic

        writer = self.log_writer
        if writer is None:
            return write_npz_atomic(path, self.log_arrays)
        if Path(path) != writer.path:
            raise ConfigurationError(f"this run's log streams to {writer.path}, not {path}")
        return writer.close(_tail_arrays(self.log))

    def summary(self) -> dict:
        """JSON-ready summary: settings, per-hop metrics, failure, stop, speed."""
        failure = self.simulation.failure
        log = self.log
        return {
            "settings": self.config.settings_dict(),
            "completed": self.ok,
            "failure": None
            if failure is None
            else {"time": failure.time, "kind": failure.kind, "reason": failure.reason},
            "stopped": None if self.stopped is None else {
                "reason": self.stopped, "time": _last_time(self),
            },
            "after_last_touchdown": self.after_end,
            "log_rows": int(log.meta.get("file_rows", log.meta.get("rows", len(log)))),
            "log_every": int(log.meta.get("log_every", 1)),
            "log_rows_in_memory_every": int(log.meta.get("decimation", 1)),  # 0: none
            "backend": self.simulation.log.meta.get("backend"),
            "simulated_time": self.simulation.simulated_time,
            "wall_time": self.simulation.wall_time,
            "realtime_factor": self.simulation.realtime_factor,
            "hops": [{k: _json_number(v) for k, v in asdict(h).items()} for h in self.hops],
        }

    def table(self, limit: int | None = None) -> str:
        """Per-hop metrics as a text table (mm, degrees and % at this user-facing edge).

        Args:
            limit: Show at most this many hops (the first and last halves) and a line
                saying how many were left out; None shows every hop.
        """
        hops: Sequence[HopMetrics] = self.hops
        skipped = 0
        if limit is not None and len(hops) > limit:
            head = max(limit // 2, 1)
            tail = max(limit - head, 1)
            skipped = len(hops) - head - tail
            hops = [*hops[:head], *hops[len(hops) - tail:]]
        lines = [
            f"{'hop':>3} {'step [mm]':>10} {'v [m/s]':>8} {'apex [mm]':>10} {'plan [mm]':>10} "
            f"{'th3_td [deg]':>12} {'mu_G':>8} {'mu_plan':>8} {'ZMP mrg [mm]':>12} "
            f"{'fric mrg':>8}"
        ]
        for h in hops:
            if skipped and h.index == hops[max(limit // 2, 1)].index:  # type: ignore[operator]
                lines.append(f"... {skipped} hops not shown (all in summary.json)")
            lines.append(
                f"{h.index:3d} {1e3 * h.step_length:10.2f} {h.flight_velocity:8.4f} "
                f"{1e3 * h.foot_apex:10.2f} {1e3 * h.foot_apex_planned:10.2f} "
                f"{math.degrees(h.theta3_touchdown):12.3f} {h.mu_G:8.4f} {h.mu_G_planned:8.4f} "
                f"{1e3 * h.zmp_margin:12.2f} {h.friction_margin:8.3f}"
            )
        failure = self.simulation.failure
        if failure is not None:
            lines.append(f"FAILED: {failure}")
        return "\n".join(lines)


def _json_number(value: object) -> object:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _last_time(result: ExperimentResult) -> float:
    """The time of the run's last logged row [s]."""
    meta = result.log.meta
    if "last_time" in meta:
        return float(meta["last_time"])
    return float(result.log.t[-1]) if len(result.log) else 0.0


def _tail_arrays(log: SimulationLog) -> dict[str, np.ndarray]:
    """The non-row arrays of the log schema (events, failure, meta)."""
    arrays = log.to_arrays()
    meta = dict(log.meta)
    meta.pop("decimation", None)
    arrays["meta_json"] = np.array(json.dumps(meta, sort_keys=True))
    return {k: v for k, v in arrays.items() if k not in _row_keys(log)}


def _row_keys(log: SimulationLog) -> tuple[str, ...]:
    """The per-row arrays of ``log`` (the schema's, and any a newer simulator adds)."""
    return tuple(
        f.name for f in dataclasses.fields(log) if isinstance(getattr(log, f.name), np.ndarray)
    )
