"""The margin assembly: each constraint family's slack sample by sample, reduced to margins.

The slacks of a batch are one array (constraints x candidates x hop samples), the hop's
samples in the order [stance (N), flight (N), impact (1)]. Each constraint's margin is its
smallest slack; the binding constraint of a feasible hop is the tightest, of an infeasible
one the first violated along the hop (ties: the worst).
"""

from __future__ import annotations

import numpy as np

from pinhop.feasibility.constraints import CONSTRAINTS, PHASES, FeasibilityLimits
from pinhop.feasibility.flight import Flights
from pinhop.feasibility.result import STATUS_FEASIBLE, STATUS_INFEASIBLE, Outcome
from pinhop.feasibility.stance import Stance

_K = {name: k for k, name in enumerate(CONSTRAINTS)}
_JOINTS = ("ankle", "knee", "hip")


# -- slacks per constraint family ------------------------------------------------------------


def _ground_slacks(slack: np.ndarray, st: Stance, lim: FeasibilityLimits, toe: float,
                   heel: float) -> None:
    """ZMP within the foot, friction cone, positive normal force: the stance, lift-off out."""
    n = st.zmp.shape[1]
    f = lim.friction
    slack[_K["zmp_toe"], :, :n] = (toe - st.zmp) / toe
    slack[_K["zmp_heel"], :, :n] = (st.zmp + heel) / heel
    slack[_K["friction"], :, :n] = (f - st.ratio) / f
    slack[_K["normal_force"], :, :n] = st.normal


def _actuator_slacks(slack: np.ndarray, st: Stance, fl: Flights, own: np.ndarray,
                     lim: FeasibilityLimits, parts: tuple[slice, slice]) -> None:
    """Torque, speed and power of each joint, in the stance and (knee, hip) in the flight."""
    stance, flight = parts
    for j, joint in enumerate(_JOINTS):
        t_lim, v_lim, p_lim = lim.torque[j], lim.speed[j], lim.power[j]
        tau_st, rate_st = st.torques[j], st.joint_rates[j]
        slack[_K[f"{joint}_torque"], :, stance] = 1.0 - np.abs(tau_st) / t_lim
        slack[_K[f"{joint}_speed"], :, stance] = 1.0 - np.abs(rate_st) / v_lim
        power_st = np.abs(tau_st * rate_st)
        slack[_K[f"{joint}_power"], :, stance] = 1.0 - power_st / p_lim
        if j == 0:
            continue  # the ankle drives nothing in flight
        tau_f = fl.tau[j][own]
        rate_f = fl.zd[j - 1][own]
        slack[_K[f"{joint}_torque"], :, flight] = 1.0 - np.abs(tau_f) / t_lim
        slack[_K[f"{joint}_speed"], :, flight] = 1.0 - np.abs(rate_f) / v_lim
        slack[_K[f"{joint}_power"], :, flight] = 1.0 - np.abs(tau_f * rate_f) / p_lim


def _range_slacks(slack: np.ndarray, st: Stance, fl: Flights, own: np.ndarray,
                  lim: FeasibilityLimits, parts: tuple[slice, slice]) -> None:
    """Knee and hip within their ranges, normalised by the half range."""
    stance, flight = parts
    for j, (name, (lo, hi)) in enumerate((("knee_range", lim.knee_range),
                                           ("hip_range", lim.hip_range))):
        half = 0.5 * (hi - lo)
        for part, values in ((stance, st.q[j]), (flight, fl.z[j][own])):
            slack[_K[name], :, part] = np.minimum(values - lo, hi - values) / half


def _clearance_slacks(slack: np.ndarray, st: Stance, fl: Flights, own: np.ndarray,
                      lim: FeasibilityLimits, lengths: tuple, steps: tuple,
                      parts: tuple[slice, slice]) -> None:
    """Knee and hip above the ground in the stance; the foot above the terrain in flight."""
    stance, flight = parts
    lam, delta = steps
    l1, l2, _ = lengths
    knee_h = l1 * np.sin(st.ang[0])
    hip_h = knee_h + l2 * np.sin(st.ang[1])
    slack[_K["leg_clearance"], :, stance] = np.minimum(knee_h, hip_h) / l1
    # the foot above the terrain: the take-off level, then the foothold's behind the edge
    fx, fy = fl.foot[0][own], fl.foot[1][own]
    edge = (lam - lim.edge_setback)[:, None]
    terrain = np.where((delta[:, None] != 0.0) & (fx >= edge), delta[:, None], 0.0)
    tol = lim.ground_tolerance
    slack[_K["foot_clearance"], :, flight] = (fy - terrain + tol) / tol


def _impact_slacks(slack: np.ndarray, p_x: np.ndarray, p_y: np.ndarray, scale: np.ndarray,
                   friction: float) -> None:
    """The touch-down percussion pushes (normalised by M nu) and lies in the friction cone."""
    slack[_K["impact_percussion"], :, -1] = p_y / scale
    with np.errstate(divide="ignore", invalid="ignore"):
        slack[_K["impact_friction"], :, -1] = np.where(
            p_y > 0.0, (friction - np.abs(p_x) / p_y) / friction, np.nan
        )


def hop_slacks(ev, fl: Flights, imp: dict, st: Stance, own: np.ndarray,  # noqa: ANN001
               objectives: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """(K, B, 2 N + 1) slacks of every constraint at every sample of the hop.

    Args:
        ev: The evaluator (limits, parameters, leg body, grid).
        fl: The flights.
        imp: Their impacts.
        st: The stances.
        own: Each row's flight.
        objectives: nu, lambda, delta of each row.
    """
    nu, lam, delta = objectives
    lim, p, n_s = ev.limits, ev.params, ev._s.size
    total = 2 * n_s + 1
    slack = np.full((len(CONSTRAINTS), own.size, total), np.nan)
    parts = (slice(0, n_s), slice(n_s, 2 * n_s))
    _ground_slacks(slack, st, lim, p.toe_length, p.heel_length)
    _actuator_slacks(slack, st, fl, own, lim, parts)
    _range_slacks(slack, st, fl, own, lim, parts)
    _clearance_slacks(slack, st, fl, own, lim, ev.body.lengths, (lam, delta), parts)
    _impact_slacks(slack, imp["p_x"][own], imp["p_y"][own], ev.body.M * nu, lim.friction)
    # a stance with T_st <= 0 cannot be planned: nothing in it is evaluated
    slack[:, ~st.good, :n_s] = np.nan
    slack[_K["stance_time"], :, 0] = st.T_st / st.period
    return slack


# -- margins and the binding constraint ------------------------------------------------------


def hop_times(s: np.ndarray, st: Stance, T_fl: np.ndarray) -> np.ndarray:
    """(B, 2 N + 1) hop time of each sample [s]: -T_st..0 stance, 0..T_fl flight, impact."""
    n_s = s.size
    times = np.empty((T_fl.size, 2 * n_s + 1))
    times[:, :n_s] = (s[None, :] - 1.0) * np.where(st.good, st.T_st, 0.0)[:, None]
    times[:, n_s:2 * n_s] = s[None, :] * T_fl[:, None]
    times[:, -1] = T_fl
    return times


def reduce_slacks(slack: np.ndarray, times: np.ndarray) -> tuple:
    """Each constraint's margin, with the time and phase of its tightest and first violation.

    Returns:
        (value, (worst time, worst phase), first violation time, first violation phase),
        arrays (K, B).
    """
    n_s = (slack.shape[2] - 1) // 2
    phase_of = np.concatenate((np.zeros(n_s, int), np.ones(n_s, int), [2]))
    with np.errstate(invalid="ignore"):
        filled = np.where(np.isnan(slack), np.inf, slack)
        worst = np.argmin(filled, axis=2)  # (K, B)
        value = np.take_along_axis(filled, worst[:, :, None], 2)[:, :, 0]
        violated = slack < 0.0
        first = np.argmax(violated, axis=2)
    value = np.where(np.isinf(value), np.nan, value)
    keep_time = np.broadcast_to(times[None], slack.shape)
    binding_times = (
        np.take_along_axis(keep_time, worst[:, :, None], 2)[:, :, 0], phase_of[worst]
    )
    first_violation = np.take_along_axis(keep_time, first[:, :, None], 2)[:, :, 0]
    return value, binding_times, first_violation, phase_of[first]


def choose_binding(out: Outcome, ok: np.ndarray, binding_times: tuple,
                   first_violation: np.ndarray, first_phase: np.ndarray) -> None:
    """Status and binding constraint of the planned rows ``ok`` (see the module docstring)."""
    m = out.margins[:, ok]
    ts, ph = binding_times
    feasible = np.all(np.nan_to_num(m, nan=1.0) >= 0.0, axis=0)
    out.status[ok] = np.where(feasible, STATUS_FEASIBLE, STATUS_INFEASIBLE)
    # infeasible: the first violation along the hop (ties: the worst); feasible: the
    # tightest constraint
    first_time = np.where(np.nan_to_num(m, nan=1.0) < 0.0, first_violation, np.inf)
    key = np.where(feasible[None, :], np.nan_to_num(m, nan=np.inf), first_time)
    tie = np.where(feasible[None, :], 0.0, np.nan_to_num(m, nan=np.inf))
    order = np.lexsort((tie, key), axis=0)[0]
    cols = np.arange(ok.size)
    out.binding[ok] = np.array(CONSTRAINTS, dtype=object)[order]
    out.bmargin[ok] = m[order, cols]
    out.btime[ok] = np.where(feasible, ts[order, cols], first_violation[order, cols])
    out.phase[ok] = np.where(
        feasible, np.array(PHASES, dtype=object)[ph[order, cols]],
        np.array(PHASES, dtype=object)[first_phase[order, cols]],
    )


__all__ = ["choose_binding", "hop_slacks", "hop_times", "reduce_slacks"]
