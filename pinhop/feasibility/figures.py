"""The plan's key figures stored with each evaluation (:data:`~.result.FIGURE_COLUMNS`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from pinhop.feasibility.flight import Flights
from pinhop.feasibility.result import FIGURE_COLUMNS
from pinhop.feasibility.stance import Stance


def _stance_ground_figures(sel: dict[str, np.ndarray], ok: np.ndarray, st: Stance) -> None:
    """ZMP range and friction peak of the stance (NaN where nothing was evaluated)."""
    good = st.good
    with np.errstate(divide="ignore", invalid="ignore"):
        masked_zmp = np.where(good[:, None], st.zmp, np.nan)
        masked_ratio = np.where(good[:, None], st.ratio, np.nan)
    all_nan = np.all(np.isnan(masked_zmp), axis=1)
    safe_zmp = np.where(all_nan[:, None], 0.0, masked_zmp)
    sel["zmp_min"][ok] = np.where(all_nan, np.nan, np.nanmin(safe_zmp, axis=1))
    sel["zmp_max"][ok] = np.where(all_nan, np.nan, np.nanmax(safe_zmp, axis=1))
    safe_ratio = np.where(all_nan[:, None], 0.0, masked_ratio)
    sel["friction_peak"][ok] = np.where(all_nan, np.nan, np.nanmax(safe_ratio, axis=1))


def _peak_figures(sel: dict[str, np.ndarray], ok: np.ndarray, st: Stance, fl: Flights,
                  own: np.ndarray) -> None:
    """Peak joint torques and speeds over the stance and the flight."""
    good = st.good
    peak_st = np.where(good[None, :], np.max(np.abs(st.torques), axis=2), np.nan)
    sel["peak_torque_ankle"][ok] = peak_st[0]
    sel["peak_torque_knee"][ok] = np.fmax(peak_st[1], np.max(np.abs(fl.tau[1][own]), axis=1))
    sel["peak_torque_hip"][ok] = np.fmax(peak_st[2], np.max(np.abs(fl.tau[2][own]), axis=1))
    peak_v = np.where(good[None, :], np.max(np.abs(st.joint_rates), axis=2), np.nan)
    sel["peak_speed_knee"][ok] = np.fmax(peak_v[1], np.max(np.abs(fl.zd[0][own]), axis=1))
    sel["peak_speed_hip"][ok] = np.fmax(peak_v[2], np.max(np.abs(fl.zd[1][own]), axis=1))


def fill_figures(figures: dict[str, np.ndarray], ok: np.ndarray, plans: list[Any],
                 own: np.ndarray, fl: Flights, imp: dict, st: Stance) -> None:
    """Write the key figures of the planned rows ``ok`` into ``figures``.

    Args:
        figures: One column per :data:`FIGURE_COLUMNS` name (filled in place).
        ok: The planned rows.
        plans: The flight plans.
        own: Each planned row's flight.
        fl: The flights.
        imp: Their impacts.
        st: The stances.
    """
    sel = {name: figures[name] for name in FIGURE_COLUMNS}
    p_x, p_y = imp["p_x"][own], imp["p_y"][own]
    sel["T_fl"][ok] = fl.T[own]
    sel["T_st"][ok] = st.T_st
    sel["mu_G"][ok] = [plans[k].mu_G for k in own]
    sel["theta3dot_td"][ok] = [plans[k].theta3dot_td for k in own]
    sel["hop_height"][ok] = [plans[k].hop_height for k in own]
    sel["foot_apex"][ok] = np.max(fl.foot[1][own], axis=1)
    sel["flight_passes"][ok] = [plans[k].passes for k in own]
    sel["impact_px"][ok] = p_x
    sel["impact_py"][ok] = p_y
    with np.errstate(divide="ignore", invalid="ignore"):
        sel["impact_friction_ratio"][ok] = np.abs(p_x) / p_y
    _stance_ground_figures(sel, ok, st)
    _peak_figures(sel, ok, st, fl, own)


__all__ = ["fill_figures"]
