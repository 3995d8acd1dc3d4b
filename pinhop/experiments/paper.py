"""The paper's two experiments (section 4), run closed loop on the compliant ground.

* :func:`steady_state_config` -- section 4.1: nu = 1 m/s, lambda = 0.4 m, delta = 0, the paper's
  take-off and touch-down shapes, hop after hop;
* :func:`transition_config` -- section 4.2: a first hop as in 4.1, the next with step length and
  velocity +20 % in one hop, then steady at the new values.

:func:`run_experiment` executes an :class:`ExperimentConfig` with the
:class:`~pinhop.control.hopping.HoppingController` in pinhop's
:class:`~pinhop.sim.simulator.Simulator` and measures every hop (:class:`HopMetrics`).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from pinhop.control.hopping import ControllerSettings, HoppingController, HopRecord
from pinhop.deprecation import deprecated_alias
from pinhop.errors import ConfigurationError
from pinhop.experiments.streaming import (
    HopMeter,
    S,
    StreamingNpzWriter,
)
from pinhop.experiments.streaming import body_angles as body_angles
from pinhop.model.analytic import cog_velocity
from pinhop.model.robot import Robot, load_robot
from pinhop.planning.flight import PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN, HopObjective
from pinhop.planning.limits import DEFAULT_FRICTION
from pinhop.planning.sequence import HopSpec
from pinhop.sim.ground import GroundParameters
from pinhop.sim.log import TOUCHDOWN, LogRecorder, SimulationLog
from pinhop.sim.simulator import (
    DEFAULT_DT_FLIGHT,
    DEFAULT_DT_STANCE,
    SimulationResult,
    Simulator,
)
from pinhop.sim.stop import Polling, StopCondition
from pinhop.sim.terrain import FlatTerrain, Terrain
from pinhop.validation import check_fields

#: Duration after a touch-down excluded from the friction margin [s]: the foot lands with
#: Xdot_F = -1 m/s (the paper's kick) and slides until the compliant ground's friction stops it.
IMPACT_WINDOW = 0.01

#: Fraction of the weight below which stance rows are left out of the ZMP and friction
#: margins [-]: as the foot unloads at lift-off, R_y and the ankle torque vanish together
#: and their ratio is dominated by sub-millimetre tracking errors (the truncation keeps the
#: ZMP in the foot there regardless).
LOADED_FRACTION = 0.2

#: Section 4.1's hop: objectives, shapes, default foot motion and clearance.
PAPER_HOP = HopSpec(objective=PAPER_OBJECTIVE, takeoff=PAPER_TAKEOFF, touchdown=PAPER_TOUCHDOWN)


@dataclass(frozen=True)
class ExperimentConfig:
    """Everything that defines a closed-loop run.

    Attributes:
        name: Short name ("steady", "transition", ...).
        hops: The flights to execute, in order; the run ends at the last one's touch-down.
        controller: Controller settings (gains, feed-forward, truncation).
        ground: Parameters of the simulated ("real") ground.
        terrain: Terrain height profile.
        dt_flight: Integrator step in flight [s].
        dt_stance: Integrator step in stance [s].
        friction: Friction coefficient used for the per-hop friction margins [-]; the
            simulated ground's own coefficient is ``ground.friction``.
    """

    name: str
    hops: tuple[HopSpec, ...]
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    ground: GroundParameters = field(default_factory=GroundParameters)
    terrain: Terrain = field(default_factory=FlatTerrain)
    dt_flight: float = DEFAULT_DT_FLIGHT
    dt_stance: float = DEFAULT_DT_STANCE
    friction: float = DEFAULT_FRICTION

    def __post_init__(self) -> None:
        """Reject an empty hop list, foreign hop objects, wrong types and bad numbers."""
        if not isinstance(self.name, str) or not self.name:
            raise ConfigurationError(
                f"experiment name must be a non-empty string, got {self.name!r}"
            )
        if isinstance(self.hops, list):  # a list of hops is as good as a tuple
            object.__setattr__(self, "hops", tuple(self.hops))
        if not isinstance(self.hops, tuple):
            raise ConfigurationError(
                f"experiment '{self.name}': hops must be a tuple of HopSpec, "
                f"got {type(self.hops).__name__}"
            )
        check_fields(self)  # controller, ground: their classes; dt, friction: numbers
        if not callable(getattr(self.terrain, "height", None)):
            raise ConfigurationError(
                f"experiment '{self.name}': terrain must be a Terrain (with height(x)), "
                f"got {type(self.terrain).__name__}"
            )
        if not self.hops:
            raise ConfigurationError(f"experiment '{self.name}' needs at least one hop")
        for k, hop in enumerate(self.hops):
            if not isinstance(hop, HopSpec):
                raise ConfigurationError(
                    f"experiment '{self.name}': hops[{k}] must be a HopSpec, "
                    f"got {type(hop).__name__}"
                )
        for name in ("dt_flight", "dt_stance", "friction"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigurationError(
                    f"experiment '{self.name}': {name} must be a positive number, got {value!r}"
                )

    def settings_dict(self) -> dict:
        """The settings as plain JSON-ready values (SI units, radians)."""
        return {
            "name": self.name,
            "hop_count": len(self.hops),
            "hops": [
                {
                    "velocity": h.objective.velocity,
                    "step_length": h.objective.step_length,
                    "step_height": h.objective.step_height,
                    "takeoff": [h.takeoff.theta12, h.takeoff.theta23, h.takeoff.theta3],
                    "touchdown": [h.touchdown.theta12, h.touchdown.theta23, h.touchdown.theta3],
                }
                for h in self.hops
            ],
            "controller": asdict(self.controller),
            "ground": asdict(self.ground),
            "terrain": repr(self.terrain),
            "friction_for_margins": self.friction,
            "dt_flight": self.dt_flight,
            "dt_stance": self.dt_stance,
        }


#: Most hops of :func:`steady_state_config` and :func:`transition_config` (a run of 1e6
#: hops simulates about 4.5 days; beyond, the hop list alone would take gigabytes).
MAX_HOPS = 1_000_000


def steady_state_config(hops: int = 20, **kwargs: object) -> ExperimentConfig:
    """The configuration of section 4.1: ``hops`` identical hops at 1 m/s, 0.4 m, 0 m."""
    if isinstance(hops, bool) or not isinstance(hops, int) or not 1 <= hops <= MAX_HOPS:
        raise ConfigurationError(f"hops must be an integer in [1, {MAX_HOPS}], got {hops!r}")
    return ExperimentConfig(name="steady", hops=(PAPER_HOP,) * hops, **kwargs)  # type: ignore[arg-type]


def transition_config(hops: int = 20, factor: float = 1.2, **kwargs: object) -> ExperimentConfig:
    """The configuration of section 4.2: one hop as 4.1, then step and velocity x ``factor``."""
    if isinstance(hops, bool) or not isinstance(hops, int) or not 2 <= hops <= MAX_HOPS:
        raise ConfigurationError(
            f"the transition needs an integer number of hops in [2, {MAX_HOPS}], got {hops!r}"
        )
    if not (math.isfinite(factor) and factor > 0.0):
        raise ConfigurationError(f"factor must be positive, got {factor}")
    o = PAPER_OBJECTIVE
    changed = HopSpec(
        objective=HopObjective(factor * o.velocity, factor * o.step_length, o.step_height),
        takeoff=PAPER_TAKEOFF,
        touchdown=PAPER_TOUCHDOWN,
    )
    return ExperimentConfig(
        name="transition", hops=(PAPER_HOP,) + (changed,) * (hops - 1), **kwargs  # type: ignore[arg-type]
    )


#: Deprecated names (they read as computations but return a configuration), kept one release.
steady_state = deprecated_alias(steady_state_config, "steady_state")
transition = deprecated_alias(transition_config, "transition")


@dataclass(frozen=True, slots=True)
class HopMetrics:
    """What one hop achieved (flight k and the stance that follows it). SI units, radians.

    Attributes:
        index: Hop number k.
        takeoff_time: Time the foot left the ground [s].
        touchdown_time: Time it landed [s] (a run ending in flight has no metrics for it).
        step_length: Horizontal distance from the previous foothold [m].
        step_height: Vertical distance from the previous foothold [m].
        step_length_planned: The objective lambda [m].
        flight_velocity: Mean forward COG velocity over the flight [m/s].
        flight_velocity_planned: The objective nu [m/s].
        foot_apex: Highest foot height above the take-off foothold in flight [m].
        foot_apex_planned: The plan's own apex above the take-off foothold [m].
        theta3_touchdown: Body angle at touch-down [rad].
        theta3_touchdown_planned: Desired body angle at touch-down [rad].
        mu_G: Mean angular momentum about the COG over the flight [kg m^2/s].
        mu_G_planned: The plan's mu_G [kg m^2/s].
        flight_time: Measured flight duration [s].
        flight_time_planned: T_fl [s].
        zmp_min: Smallest ZMP ahead of the ankle in the following stance, while R_y >
            ``LOADED_FRACTION`` of the weight [m].
        zmp_max: Largest ZMP [m].
        zmp_margin: Smallest distance of the ZMP to a foot edge [m] (negative: tipping).
        friction_ratio: Largest |R_x| / R_y over the stance, after the impact transient
            (the first ``IMPACT_WINDOW`` seconds, while the foot arriving at -1 m/s slides
            to rest on the compliant ground) and while R_y > ``LOADED_FRACTION`` of the weight [-].
        friction_margin: friction - friction_ratio [-] (negative: slipping).
    """

    index: int
    takeoff_time: float
    touchdown_time: float
    step_length: float
    step_height: float
    step_length_planned: float
    flight_velocity: float
    flight_velocity_planned: float
    foot_apex: float
    foot_apex_planned: float
    theta3_touchdown: float
    theta3_touchdown_planned: float
    mu_G: float
    mu_G_planned: float
    flight_time: float
    flight_time_planned: float
    zmp_min: float
    zmp_max: float
    zmp_margin: float
    friction_ratio: float
    friction_margin: float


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


def measure_hops(
    robot: Robot, log: SimulationLog, records: Sequence[HopRecord], friction: float
) -> HopTable:
    """Per-hop metrics from the simulation log and the controller's records.

    Time linear in the log's length (one pass of a :class:`HopMeter`).
    """
    meter = _meter(robot, log.events)
    meter(log.to_arrays())
    return hop_metrics(robot, meter, records, friction)


def _meter(robot: Robot, events: object) -> HopMeter:
    weight = robot.params.total_mass * robot.params.gravity
    return HopMeter(events, weight, LOADED_FRACTION, IMPACT_WINDOW)  # type: ignore[arg-type]


def hop_metrics(
    robot: Robot, meter: HopMeter, records: Sequence[HopRecord], friction: float
) -> HopTable:
    """Per-hop metrics from a :class:`HopMeter` that has seen every row, and the records.

    Each record is matched to the last touch-down event at or before the controller's own
    touch-down time (the controller switches on the first observation at or after the
    event and ignores contacts early in a flight).
    """
    stats = meter.finish()
    if meter.first_foot is None:
        return HopTable(np.empty((0, len(_HOP_FIELDS))))
    touchdowns = [e for e in meter.events if e.kind == TOUCHDOWN]
    touchdown_times = np.array([e.time for e in touchdowns], dtype=float)
    l_f1, l_f2 = robot.params.toe_length, robot.params.heel_length
    previous_foot = meter.first_foot.copy()
    table = np.empty((len(records), len(_HOP_FIELDS)))
    count = 0
    for k, record in enumerate(records):
        if record.touchdown_time is None:
            break
        j = int(np.searchsorted(touchdown_times, record.touchdown_time + 1e-9, side="right")) - 1
        if j < 0 or j >= len(stats):
            break
        st = stats[j]
        if st[S["flight_rows"]] == 0:
            break
        plan = record.flight
        foot = np.asarray(touchdowns[j].foot, dtype=float)
        zmp_min, zmp_max, ratio = st[S["zmp_min"]], st[S["zmp_max"]], st[S["friction_ratio"]]
        if record.stance is None:  # the run ends here: no planned stance to measure
            zmp_min = zmp_max = ratio = math.nan
        zmp_margin = (
            math.nan if math.isnan(zmp_min) else min(zmp_min + l_f2, l_f1 - zmp_max)
        )
        t_up, t_down = st[S["takeoff_time"]], st[S["touchdown_time"]]
        table[count] = (
            k, t_up, t_down,
            foot[0] - previous_foot[0], foot[1] - previous_foot[1],
            record.objective.step_length,
            st[S["flight_velocity"]], record.objective.velocity,
            st[S["foot_apex"]] - previous_foot[1], plan.foot_apex - plan.takeoff_foot[1],
            st[S["theta3_touchdown"]], plan.touchdown_shape.theta3,
            st[S["mu_G"]], plan.mu_G,
            t_down - t_up, plan.T_fl,
            zmp_min, zmp_max, zmp_margin, ratio, friction - ratio,
        )
        count += 1
        previous_foot = foot
    return HopTable(table[:count].copy())


_HOP_FIELDS = tuple(f.name for f in dataclasses.fields(HopMetrics))


class HopTable(Sequence[HopMetrics]):
    """Per-hop metrics stored column-wise: a read-only sequence of :class:`HopMetrics`.

    One float64 row per hop (168 bytes), so that a run of any length keeps its metrics in
    little memory; indexing and iteration give :class:`HopMetrics` objects.

    Args:
        rows: (n, 21) array in the field order of :class:`HopMetrics`.
    """

    __slots__ = ("_rows",)

    def __init__(self, rows: np.ndarray) -> None:
        rows = np.asarray(rows, dtype=float).reshape(-1, len(_HOP_FIELDS))
        rows.flags.writeable = False
        self._rows = rows

    def __len__(self) -> int:
        return int(self._rows.shape[0])

    def __getitem__(self, index: int | slice) -> Any:  # HopMetrics, or a HopTable for slices
        if isinstance(index, slice):
            return HopTable(self._rows[index])
        row = self._rows[index].tolist()
        return HopMetrics(int(row[0]), *row[1:])

    def __iter__(self) -> Iterator[HopMetrics]:
        for row in self._rows.tolist():
            yield HopMetrics(int(row[0]), *row[1:])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Sequence) or len(other) != len(self):
            return NotImplemented if not isinstance(other, Sequence) else False
        return all(a == b for a, b in zip(self, other, strict=True))

    __hash__ = None  # type: ignore[assignment]

    def column(self, name: str) -> np.ndarray:
        """One field for every hop, e.g. ``column("step_length")`` (read-only)."""
        return self._rows[:, _HOP_FIELDS.index(name)]

    def __repr__(self) -> str:
        return f"HopTable({len(self)} hops)"


class _RecordIndex:
    """The records' overlay intervals, to evaluate the plan over any block of times.

    Record r covers its flight ``[takeoff, min(touch-down or t_end, takeoff + T_fl)]`` and
    its stance ``[touch-down, touch-down + duration]``; later records overwrite earlier ones
    where they overlap (as the hops follow each other). A block of times touches only the
    records whose intervals reach into it, found by bisection: linear time overall.
    """

    def __init__(self, records: tuple[HopRecord, ...], t_end: float) -> None:
        self.records = records
        self.t_end = t_end
        starts, stops = [], []
        for record in records:
            end = record.touchdown_time if record.touchdown_time is not None else t_end
            stop = min(end, record.takeoff_time + record.flight.T_fl)
            if record.stance is not None and record.touchdown_time is not None:
                stop = max(stop, record.touchdown_time + record.stance.duration)
            starts.append(record.takeoff_time)
            stops.append(stop)
        self.starts = np.array(starts, dtype=float)
        self.reach = np.maximum.accumulate(np.array(stops, dtype=float)) if stops else self.starts

    def arrays(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """``planned_vcom_x``, ``planned_foot``, ``planned_mu_G``, ``planned_theta3`` at ``t``."""
        t = np.asarray(t, dtype=float)
        n = len(t)
        vx = np.full(n, np.nan)
        foot = np.full((n, 2), np.nan)
        mu = np.full(n, np.nan)
        th3 = np.full(n, np.nan)
        if n and len(self.records):
            lo = int(np.searchsorted(self.reach, t[0], side="left"))
            hi = int(np.searchsorted(self.starts, t[-1], side="right"))
            for record in self.records[lo:hi]:
                _fill_overlays(record, t, self.t_end, vx, foot, mu, th3)
        return {"planned_vcom_x": vx, "planned_foot": foot, "planned_mu_G": mu,
                "planned_theta3": th3}


def _empty_overlays(n: int) -> dict[str, np.ndarray]:
    return {"planned_vcom_x": np.full(n, np.nan), "planned_foot": np.full((n, 2), np.nan),
            "planned_mu_G": np.full(n, np.nan), "planned_theta3": np.full(n, np.nan)}


def _fill_overlays(record: HopRecord, t: np.ndarray, t_end: float, vx: np.ndarray,
                   foot: np.ndarray, mu: np.ndarray, th3: np.ndarray) -> None:
    """Write record's planned values over the rows at ``t`` its intervals cover."""
    plan = record.flight
    end = record.touchdown_time if record.touchdown_time is not None else t_end
    a = int(np.searchsorted(t, record.takeoff_time, side="left"))
    b = int(np.searchsorted(t, min(end, record.takeoff_time + plan.T_fl), side="right"))
    if b > a:
        tau = np.clip(t[a:b] - record.takeoff_time, 0.0, plan.T_fl)
        xf, yf = plan.foot(tau)
        foot[a:b] = np.stack([xf, yf], axis=1)
        vx[a:b] = plan.cog(tau, 1)[0]
        mu[a:b] = plan.mu_G
        th3[a:b] = plan.theta3(tau)
    if record.stance is not None and record.touchdown_time is not None:
        st = record.stance
        a = int(np.searchsorted(t, record.touchdown_time, side="left"))
        b = int(np.searchsorted(t, record.touchdown_time + st.duration, side="right"))
        if b > a:
            tau = t[a:b] - record.touchdown_time
            foot[a:b] = st.foothold
            th3[a:b] = st.theta3(tau)
            t12, t23, t1 = st.angles(tau, 0)
            d12, d23, d1 = st.angles(tau, 1)
            vx[a:b] = cog_velocity(  # time derivative of eqs. (1)-(2), foot at rest
                st.params, t12, t23, t1 + t12 + t23, 0.0, 0.0, d12, d23, d1 + d12 + d23
            )[0]


def planned_arrays(log: SimulationLog, records: tuple[HopRecord, ...]) -> dict[str, np.ndarray]:
    """The plan evaluated on the log's time grid, for overlays (NaN where no plan applies).

    Keys: ``planned_vcom_x`` (N,), ``planned_foot`` (N, 2), ``planned_mu_G`` (N,),
    ``planned_theta3`` (N,). Time linear in N plus the number of records.
    """
    t_end = float(log.t[-1]) if len(log.t) else 0.0
    return _RecordIndex(records, t_end).arrays(log.t)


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


#: In-memory rows of a streamed run (:func:`run_experiment` with ``log_path``) at most:
#: the figures and playback see every k-th step, k = ceil(estimated steps / this).
DEFAULT_MEMORY_ROWS = 200_000

#: Steps per simulated second used to choose that k (section 4.1 takes ~3000 at the
#: default steps; the estimate scales with 1/dt).
_STEPS_PER_SECOND_AT_DEFAULTS = 3000.0


def run_experiment(
    config: ExperimentConfig,
    robot: Robot | None = None,
    progress: bool | None = None,
    backend: str = "auto",
    *,
    interrupt: Callable[[], str | None] | None = None,
    log_path: str | Path | None = None,
    memory_rows: int = DEFAULT_MEMORY_ROWS,
    chunk_rows: int = 65536,
    log_every: int = 1,
) -> ExperimentResult:
    """Run ``config`` closed loop and measure every hop.

    The robot starts at the first planned take-off (as the paper sets its first hop
    manually); the run ends shortly after the last flight's touch-down, or at a failure
    (the log is kept up to it and ``result.simulation.failure`` says when and why), or when
    ``interrupt`` answers.

    Args:
        config: The experiment.
        robot: The robot; default :func:`load_robot`.
        progress: Show a progress bar (None: automatic).
        backend: Simulation backend, ``"auto"``, ``"native"`` or ``"python"``
            (:class:`~pinhop.sim.simulator.Simulator`).
        interrupt: Polled with the run's stop condition (``Polling.AT_CHUNKS``: at each
            contact event and controller call, and at least every ``chunk_rows`` steps); a
            non-empty answer (the reason, e.g. "SIGINT") stops the run there, with
            ``result.stopped`` set to it.
        log_path: Stream the log to this ``.npz`` file in chunks of ``chunk_rows`` rows
            (memory bounded for any run length); :meth:`ExperimentResult.write_log` then
            writes the file (every row) and ``result.log`` holds every k-th row only,
            k = ceil(estimated steps / ``memory_rows``) (``log.meta["decimation"]``).
        memory_rows: With ``log_path``: most rows kept in memory (0: none).
        chunk_rows: With ``log_path``: rows per chunk.
        log_every: With ``log_path``: write every ``log_every``-th step to the file (1:
            every step; the hops are measured on every step regardless).

    Returns:
        The result with its per-hop metrics.
    """
    if interrupt is not None and not callable(interrupt):
        raise ConfigurationError(f"interrupt must be callable, got {type(interrupt).__name__}")
    if isinstance(memory_rows, bool) or not isinstance(memory_rows, int) or memory_rows < 0:
        raise ConfigurationError(f"memory_rows must be an integer >= 0, got {memory_rows!r}")
    if isinstance(log_every, bool) or not isinstance(log_every, int) or log_every < 1:
        raise ConfigurationError(f"log_every must be an integer >= 1, got {log_every!r}")
    robot = robot if robot is not None else load_robot()
    controller = HoppingController(robot, list(config.hops), config.controller)
    q0, v0 = controller.initial_state()
    sim = Simulator(
        robot,
        ground=config.ground,
        terrain=config.terrain,
        dt_flight=config.dt_flight,
        dt_stance=config.dt_stance,
        progress=progress,
        backend=backend,
    )
    estimate = sum(h.objective.step_length / h.objective.velocity for h in config.hops)
    duration = 3.0 * estimate + 1.0
    settle = 0.02  # s of stance logged after the last touch-down, for its footfall
    stopped: list[str] = []

    def condition(observation: object, events: object) -> float | bool:
        if interrupt is not None:
            reason = interrupt()
            if reason:
                stopped.append(str(reason))
                return True
        # once the last flight has landed: end the run ``settle`` after its touch-down
        record = controller.records[-1] if controller.records else None
        if controller.done and record is not None and record.touchdown_time is not None:
            return record.touchdown_time + settle
        return False

    # polled at the events and at least at every log chunk (pinhop.sim.stop): the end time
    # is exact, and a signal's interrupt is seen within a chunk of steps
    stop = StopCondition(condition, Polling.AT_CHUNKS)

    writer = stream = recorder = None
    if log_path is not None:
        writer = StreamingNpzWriter(log_path)
        steps = estimate * _STEPS_PER_SECOND_AT_DEFAULTS * (
            DEFAULT_DT_FLIGHT + DEFAULT_DT_STANCE
        ) / (config.dt_flight + config.dt_stance)
        every = max(1, math.ceil(steps / memory_rows)) if memory_rows else 0
        stream = _Stream(writer, controller, every, log_every)
        recorder = LogRecorder(sink=stream, chunk_rows=chunk_rows)
        recorder.begin(robot.params)  # the backend does it too; the sink needs it first
        stream.meter = _meter(robot, recorder.events)
    try:
        result = sim.run(controller, q0, v0, duration, stop=stop, recorder=recorder)
        if stream is not None:
            stream.finish()
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    records = tuple(controller.records)
    kept = None
    if stream is not None:
        result, kept = stream.log(result)
        hops = hop_metrics(robot, stream.meter, records, config.friction)
    else:
        hops = measure_hops(robot, result.log, records, config.friction)
    result, after_end = _judge_the_end(result, controller, records)
    return ExperimentResult(
        config=config, robot=robot, simulation=result, records=records, hops=hops,
        stopped=stopped[0] if stopped else None, log_writer=writer, after_end=after_end,
        kept_arrays=kept,
    )


#: Failure kinds that the hold after the last touch-down does not turn into a failed run:
#: the contact criteria, which the hops' own steps are judged by up to their touch-down.
_END_EXEMPT = ("slipped", "tipped")


def _judge_the_end(
    result: SimulationResult, controller: HoppingController, records: tuple[HopRecord, ...]
) -> tuple[SimulationResult, str | None]:
    """Judge the end of a run by the criteria of its hops (a hop ends at its touch-down).

    Once the last flight has landed, the run only holds the robot for a moment to log the
    footfall; no stance was planned there. A slip or tip in that hold is reported
    (``after_end``) but is not the run's failure, as it would not be one of any earlier hop.
    """
    failure = result.failure
    last = records[-1] if records else None
    if (
        failure is None
        or not controller.done
        or last is None
        or last.touchdown_time is None
        or failure.time < last.touchdown_time
        or failure.kind not in _END_EXEMPT
    ):
        return result, None
    log = dataclasses.replace(
        result.log, failure=None, meta={**result.log.meta, "after_last_touchdown": str(failure)}
    )
    return dataclasses.replace(result, log=log, failure=None), str(failure)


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
