"""The planned overlays of a run: the controller's plans evaluated on the log's time grid."""

from __future__ import annotations

import numpy as np

from pinhop.control.hopping import HopRecord
from pinhop.model.analytic import cog_velocity
from pinhop.sim.log import SimulationLog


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
