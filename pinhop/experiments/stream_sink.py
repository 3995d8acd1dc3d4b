"""The sink of a streamed run: overlays and measurement per log chunk, compacted records."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from pinhop.control.hopping import HoppingController, HopRecord
from pinhop.experiments.overlays import _empty_overlays, _fill_overlays
from pinhop.experiments.result import _row_keys
from pinhop.experiments.streaming import HopMeter, StreamingNpzWriter, body_angles
from pinhop.planning.flight import HopObjective
from pinhop.sim.simulator import SimulationResult


@dataclass(frozen=True, slots=True)
class PlanSummary:
    """The numbers of a flight plan that its hop's metrics need (see :class:`CompactRecord`).

    Attributes:
        T_fl: Flight time [s].
        mu_G: Angular momentum about the COG [kg m^2/s].
        foot_apex: Highest planned foot height [m].
        takeoff_foot: Take-off foot position [m].
        touchdown_shape: The touch-down shape.
    """

    T_fl: float  # noqa: N815 - the paper's symbol
    mu_G: float  # noqa: N815 - the paper's symbol
    foot_apex: float
    takeoff_foot: tuple[float, float]
    touchdown_shape: object


@dataclass(frozen=True, slots=True)
class StanceSummary:
    """That a stance was planned after a hop, and its duration [s]."""

    duration: float


@dataclass(frozen=True, slots=True)
class CompactRecord:
    """A :class:`~pinhop.control.hopping.HopRecord` reduced to what its metrics need.

    A streamed run (:func:`run_experiment` with ``log_path``) replaces each record by one of
    these once its rows are logged and measured, so that memory does not grow with the plans
    of every hop; the last record stays complete. ``touchdown_q``, ``touchdown_v`` and
    ``predicted_v_plus`` are not kept.
    """

    index: int
    objective: HopObjective
    flight: PlanSummary
    takeoff_time: float
    touchdown_time: float | None
    foothold: tuple[float, float] | None
    stance: StanceSummary | None


def _compact(record: HopRecord) -> CompactRecord:
    plan = record.flight
    takeoff_foot = plan.takeoff_foot  # the previous foothold's tuple: shared, not copied
    summary = PlanSummary(plan.T_fl, plan.mu_G, plan.foot_apex, takeoff_foot,
                          plan.touchdown_shape)
    stance = None if record.stance is None else StanceSummary(float(record.stance.duration))
    return CompactRecord(record.index, record.objective, summary, record.takeoff_time,
                         record.touchdown_time, record.foothold, stance)


def _span_end(record: HopRecord) -> float:
    """The last time any overlay of ``record`` covers [s] (inf while it is in flight)."""
    if record.touchdown_time is None:
        return math.inf
    stop = min(record.touchdown_time, record.takeoff_time + record.flight.T_fl)
    if record.stance is not None:
        stop = max(stop, record.touchdown_time + record.stance.duration)
    return stop


class _Stream:
    """The sink of a streamed run: theta3 and the overlays per chunk, then log and meter.

    A chunk is processed when the next one arrives (or at :meth:`finish`), so that the
    controller has taken every event up to its last row: the overlays are then exactly
    those of :func:`planned_arrays` over the whole log. Records whose intervals end before
    the processed rows are compacted (:class:`CompactRecord`).
    """

    def __init__(self, writer: StreamingNpzWriter, controller: HoppingController,
                 every: int, log_every: int = 1) -> None:
        self.writer = writer
        self.log_every = log_every
        self.meter: HopMeter  # set once the recorder (whose events it reads) exists
        self.controller = controller
        self.every = every
        self.pending: dict[str, np.ndarray] | None = None
        self.kept: list[dict[str, np.ndarray]] = []
        self.ends: list[dict[str, np.ndarray]] = []  # the first and the last row
        self.offset = 0
        self.compacted = 0

    def __call__(self, chunk: dict[str, np.ndarray]) -> None:
        if self.pending is not None:
            self._process(self.pending)
        self.pending = chunk

    def finish(self) -> None:
        """Process the last chunk (after the run)."""
        if self.pending is not None:
            self._process(self.pending)
            self.pending = None

    def _process(self, chunk: dict[str, np.ndarray]) -> None:
        t = chunk["t"]
        n = len(t)
        if n == 0:
            return
        rows = dict(chunk)
        rows["theta3"] = body_angles(chunk["q"])
        overlays = _empty_overlays(n)
        records = self.controller.records
        for record in records[self.compacted:]:
            _fill_overlays(record, t, math.inf, *overlays.values())
        rows.update(overlays)
        if self.log_every == 1:
            self.writer.write(rows)
        else:  # the file's rows: those whose index in the whole log is a multiple
            first = (-self.offset) % self.log_every
            self.writer.write({k: v[first::self.log_every] for k, v in rows.items()})
        self.meter(rows)
        every = self.every
        if every:  # rows whose index in the whole log is a multiple of ``every``
            first = (-self.offset) % every
            self.kept.append({k: v[first::every].copy() for k, v in rows.items()})
        if not self.ends:
            self.ends.append({k: v[:1].copy() for k, v in rows.items()})
        last_kept = every and (self.offset + n - 1) % every == 0
        self.ends[1:] = [] if last_kept else [{k: v[-1:].copy() for k, v in rows.items()}]
        self.offset += n
        horizon = float(t[-1])
        while self.compacted < len(records) - 1 and _span_end(records[self.compacted]) <= horizon:
            compact = _compact(records[self.compacted])
            records[self.compacted] = compact  # type: ignore[call-overload]
            self.compacted += 1

    def log(self, result: SimulationResult) -> tuple[SimulationResult, dict[str, np.ndarray]]:
        """``result`` with the kept rows as its log, and their theta3 and overlays.

        Every ``every``-th row (none when 0), plus the first and last rows, so that the
        log's time span is the run's.
        """
        log = result.log
        parts = (self.kept if self.every else self.ends[:1]) + self.ends[1:]
        if parts:
            columns = {k: np.concatenate([c[k] for c in parts]) for k in parts[0]}
        else:
            columns = {k: getattr(log, k)[:0] for k in _row_keys(log)}
            columns.update({"theta3": np.zeros(0), **_empty_overlays(0)})
        extra = {k: columns.pop(k) for k in list(columns) if k not in _row_keys(log)}
        rows = self.offset
        meta = {**log.meta, "rows": rows, "decimation": self.every,
                "log_every": self.log_every, "file_rows": self.writer.rows}
        if rows:
            meta["last_time"] = float(columns["t"][-1])
        log = dataclasses.replace(log, **columns, meta=meta)
        return dataclasses.replace(result, log=log), extra
