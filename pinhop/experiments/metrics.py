"""Per-hop measurements of a run: :class:`HopMetrics`, :class:`HopTable`, :func:`measure_hops`."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinhop.control.hopping import HopRecord
from pinhop.experiments.streaming import HopMeter, S
from pinhop.model.robot import Robot
from pinhop.sim.log import TOUCHDOWN, SimulationLog

#: Duration after a touch-down excluded from the friction margin [s]: the foot lands with
#: Xdot_F = -1 m/s (the paper's kick) and slides until the compliant ground's friction stops it.
IMPACT_WINDOW = 0.01

#: Fraction of the weight below which stance rows are left out of the ZMP and friction
#: margins [-]: as the foot unloads at lift-off, R_y and the ankle torque vanish together
#: and their ratio is dominated by sub-millimetre tracking errors (the truncation keeps the
#: ZMP in the foot there regardless).
LOADED_FRACTION = 0.2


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
