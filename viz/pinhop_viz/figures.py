"""The paper's Figures 2-10 from a run log, and a per-hop summary table, as PNG and SVG.

Figures 2-6 (section 4.1) and 7-10 (section 4.2) plot the same five quantities against
time: the COG's forward velocity, the foot's horizontal and vertical position, the angular
momentum about the COG and the body angle. Each figure here draws the simulated value, the
planned value over it (dashed; gaps where no plan exists) and shades the stance phases.

Figures are built on :class:`matplotlib.figure.Figure` directly, never through ``pyplot``:
rendering goes through the Agg (PNG) and SVG backends, no window ever opens and the
caller's matplotlib state (backend, current figure) is left alone.

Log schema (a mapping of arrays, a dict, an ``np.load`` archive, or the path of an npz):

=================  =======  ============================================================
key                shape    meaning
=================  =======  ============================================================
t                  (N,)     time [s], non-decreasing
phase              (N,)     0 flight, 1 stance
com                (N, 2)   COG position [m]
vcom               (N, 2)   COG velocity [m/s]
foot               (N, 2)   ankle point F [m]
mu_G               (N,)     angular momentum about the COG [kg m^2/s]
theta3             (N,)     body angle [rad]; if absent it is computed from ``q`` (N, 6),
                            theta3 = theta1 + theta12 + theta23
planned_vcom_x     (N,)     optional: planned forward COG velocity [m/s], NaN = no plan
planned_foot       (N, 2)   optional: planned foot position [m]
planned_mu_G       (N,)     optional: planned mu_G [kg m^2/s]
planned_theta3     (N,)     optional: planned theta3 [rad]
=================  =======  ============================================================

Hops: a sequence of mappings, one per hop, with the keys of :data:`HOP_COLUMNS` (SI units,
radians; NaN or None where a value does not exist).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from pinhop.atomic import atomic_path
from pinhop.errors import ConfigurationError

REQUIRED_KEYS = ("t", "phase", "com", "vcom", "foot", "mu_G")
FORMATS = ("png", "svg")
PNG_DPI = 150
#: Most samples drawn per line: a log at 1e-4 s has 10^5 rows, far more than a figure
#: resolves; the rows at phase changes (impacts, take-offs) are always kept.
MAX_PLOT_POINTS = 4000
#: Most hop rows in the table; longer runs show the first and the last half of them.
MAX_TABLE_ROWS = 40

SIMULATED_STYLE: dict[str, Any] = {"color": "tab:blue", "linewidth": 1.4, "label": "simulated"}
PLANNED_STYLE: dict[str, Any] = {
    "color": "tab:orange",
    "linewidth": 1.2,
    "linestyle": "--",
    "label": "planned",
}
STANCE_COLOR = "0.88"


@dataclass(frozen=True)
class HopColumn:
    """One column of the per-hop table.

    Attributes:
        key: Key in each hop's mapping (SI units, radians).
        header: Column header, with the displayed unit.
        scale: Factor from the SI value to the displayed one.
        fmt: Format of the displayed value.
    """

    key: str
    header: str
    scale: float
    fmt: str


#: The table's columns, in order.
HOP_COLUMNS = (
    HopColumn("step_length", "step length\n[m]", 1.0, "{:.4f}"),
    HopColumn("flight_velocity", "flight velocity\n[m/s]", 1.0, "{:.4f}"),
    HopColumn("foot_apex", "foot apex\n[mm]", 1e3, "{:.2f}"),
    HopColumn("foot_apex_planned", "planned apex\n[mm]", 1e3, "{:.2f}"),
    HopColumn("theta3_touchdown", "theta3 at td\n[deg]", 180.0 / math.pi, "{:.3f}"),
    HopColumn("zmp_margin", "ZMP margin\n[mm]", 1e3, "{:.1f}"),
    HopColumn("friction_margin", "friction margin\n(f - max |R_x|/R_y)", 1.0, "{:.3f}"),
)


@dataclass(frozen=True)
class _Panel:
    name: str
    title: str
    ylabel: str
    simulated: np.ndarray
    planned: np.ndarray | None


def _load(log: Mapping[str, Any] | str | os.PathLike[str]) -> Mapping[str, Any]:
    if isinstance(log, str | os.PathLike):
        path = Path(log)
        if not path.is_file():
            raise ConfigurationError(f"run log not found: {path}")
        with np.load(path, allow_pickle=False) as archive:
            return {key: archive[key] for key in archive.files}
    if not hasattr(log, "keys") or not hasattr(log, "__getitem__"):
        raise ConfigurationError(
            f"log must be a mapping of arrays or the path of an npz file, got {type(log).__name__}"
        )
    return log


def _array(log: Mapping[str, Any], key: str, shape: tuple[int, ...], finite: bool) -> np.ndarray:
    try:
        arr = np.asarray(log[key], dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"log['{key}'] is not a numeric array: {exc}") from exc
    if arr.shape != shape:
        raise ConfigurationError(
            f"log['{key}'] must have shape {shape} (N = len(log['t'])), got {arr.shape}"
        )
    if finite and not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"log['{key}'] contains NaN or infinity")
    if not finite and np.any(np.isinf(arr)):
        raise ConfigurationError(f"log['{key}'] contains infinity (use NaN where no plan exists)")
    return arr


def _theta3(log: Mapping[str, Any], n: int) -> np.ndarray:
    if "theta3" in log:
        return _array(log, "theta3", (n,), finite=True)
    if "q" in log:
        q = _array(log, "q", (n, 6), finite=True)
        # theta3 = theta1 + theta12 + theta23, unwrapped so a full turn stays continuous.
        return np.unwrap(np.arctan2(q[:, 3], q[:, 2])) + q[:, 4] + q[:, 5]
    raise ConfigurationError("log is missing key 'theta3' (and has no 'q' to compute it from)")


def _panels(log: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, list[_Panel]]:
    missing = [key for key in REQUIRED_KEYS if key not in log]
    if missing:
        raise ConfigurationError(f"log is missing key(s) {missing}; it needs {list(REQUIRED_KEYS)}")
    t = np.asarray(log["t"], dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ConfigurationError(f"log['t'] must be a 1-D array of >= 2 times, got {t.shape}")
    n = t.size
    t = _array(log, "t", (n,), finite=True)
    if np.any(np.diff(t) < 0.0):
        k = int(np.argmax(np.diff(t) < 0.0))
        raise ConfigurationError(f"log['t'] decreases at index {k + 1} ({t[k]} -> {t[k + 1]} s)")
    phase = _array(log, "phase", (n,), finite=True)
    if not np.all(np.isin(phase, (0.0, 1.0))):
        raise ConfigurationError("log['phase'] must hold 0 (flight) or 1 (stance) only")
    vcom = _array(log, "vcom", (n, 2), finite=True)
    _array(log, "com", (n, 2), finite=True)
    foot = _array(log, "foot", (n, 2), finite=True)
    mu_g = _array(log, "mu_G", (n,), finite=True)
    theta3 = _theta3(log, n)

    def planned(key: str, shape: tuple[int, ...]) -> np.ndarray | None:
        return _array(log, key, shape, finite=False) if key in log else None

    planned_foot = planned("planned_foot", (n, 2))
    planned_theta3 = planned("planned_theta3", (n,))
    panels = [
        _Panel(
            "forward_velocity",
            r"Forward velocity of the COG $\dot X_G$",
            r"$\dot X_G$ [m/s]",
            vcom[:, 0],
            planned("planned_vcom_x", (n,)),
        ),
        _Panel(
            "foot_horizontal",
            r"Horizontal position of the foot $X_F$",
            r"$X_F$ [m]",
            foot[:, 0],
            None if planned_foot is None else planned_foot[:, 0],
        ),
        _Panel(
            "foot_vertical",
            r"Vertical position of the foot $Y_F$",
            r"$Y_F$ [m]",
            foot[:, 1],
            None if planned_foot is None else planned_foot[:, 1],
        ),
        _Panel(
            "angular_momentum",
            r"Angular momentum about the COG $\mu_G$",
            r"$\mu_G$ [kg m$^2$/s]",
            mu_g,
            planned("planned_mu_G", (n,)),
        ),
        _Panel(
            "body_angle",
            r"Absolute angle of the upper body $\theta_3$",
            r"$\theta_3$ [deg]",
            np.degrees(theta3),
            None if planned_theta3 is None else np.degrees(planned_theta3),
        ),
    ]
    return t, phase.astype(int), panels


def phase_spans(t: np.ndarray, phase: np.ndarray, value: int = 1) -> list[tuple[float, float]]:
    """Time intervals where ``phase == value`` (stance by default).

    A run of samples ``i..j`` with the phase spans ``[t[i], t[j + 1]]`` (up to the first
    sample of the next phase, so consecutive spans tile the time axis), or ``[t[i], t[-1]]``
    for the last run.
    """
    inside = np.asarray(phase) == value
    edges = np.diff(np.concatenate([[False], inside, [False]]).astype(int))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)  # one past the run's last sample
    last = len(t) - 1
    return [(float(t[s]), float(t[min(int(e), last)])) for s, e in zip(starts, ends, strict=True)]


def plot_indices(phase: np.ndarray, max_points: int = MAX_PLOT_POINTS) -> np.ndarray:
    """Indices of the samples drawn: an even stride, plus both sides of every phase change."""
    n = len(phase)
    if n <= max_points:
        return np.arange(n)
    stride = np.arange(0, n, math.ceil(n / max_points))
    change = np.flatnonzero(np.diff(phase) != 0)
    return np.unique(np.concatenate([stride, change, change + 1, [n - 1]]))


def _draw_panel(ax: Axes, t: np.ndarray, phase: np.ndarray, panel: _Panel) -> None:
    for start, end in phase_spans(t, phase):
        ax.axvspan(start, end, color=STANCE_COLOR, linewidth=0, zorder=0)
    idx = plot_indices(phase)
    ax.plot(t[idx], panel.simulated[idx], **SIMULATED_STYLE)
    handles: list[Artist] = [ax.lines[-1]]
    if panel.planned is not None and np.any(np.isfinite(panel.planned)):
        ax.plot(t[idx], panel.planned[idx], **PLANNED_STYLE)
        handles.append(ax.lines[-1])
    handles.append(Patch(color=STANCE_COLOR, label="stance"))
    ax.legend(handles=handles, loc="best", fontsize="small", framealpha=0.9)
    ax.set_xlim(t[0], t[-1])
    ax.set_xlabel("t [s]")
    ax.set_ylabel(panel.ylabel)
    ax.grid(True, linewidth=0.4, alpha=0.6)


def _cell(hop: Mapping[str, Any], column: HopColumn, index: int) -> str:
    value = hop[column.key]
    if value is None:
        return "-"
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(
            f"hops[{index}]['{column.key}'] must be a number, got {value!r}"
        ) from exc
    if math.isnan(number):
        return "-"
    if math.isinf(number):
        raise ConfigurationError(f"hops[{index}]['{column.key}'] is infinite")
    return column.fmt.format(number * column.scale)


def _table_figure(hops: Sequence[Mapping[str, Any]], title: str | None) -> Figure:
    if isinstance(hops, Mapping | str) or not isinstance(hops, Sequence):
        raise ConfigurationError(
            f"hops must be a sequence of per-hop mappings, got {type(hops).__name__}"
        )
    for index, hop in enumerate(hops):
        if not isinstance(hop, Mapping):
            raise ConfigurationError(f"hops[{index}] must be a mapping, got {type(hop).__name__}")
        missing = [c.key for c in HOP_COLUMNS if c.key not in hop]
        if missing:
            raise ConfigurationError(f"hops[{index}] is missing key(s) {missing}")
    rows = [[str(i + 1)] + [_cell(h, c, i) for c in HOP_COLUMNS] for i, h in enumerate(hops)]
    if len(rows) > MAX_TABLE_ROWS:
        half = MAX_TABLE_ROWS // 2
        gap = [f"... {len(rows) - 2 * half} hops ..."] + [""] * len(HOP_COLUMNS)
        rows = rows[:half] + [gap] + rows[-half:]
    headers = ["hop"] + [c.header for c in HOP_COLUMNS]
    height = 0.6 + 0.27 * (len(rows) + 2)  # [in]: title, header (two lines), rows
    fig = Figure(figsize=(11.0, height), layout="constrained")
    ax = fig.add_subplot()
    ax.axis("off")
    heading = "Per-hop summary" if title is None else f"{title}: per-hop summary"
    ax.set_title(heading, fontsize="large")
    if not rows:
        ax.text(0.5, 0.5, "no completed hop", ha="center", va="center", transform=ax.transAxes)
        return fig
    table = ax.table(cellText=rows, colLabels=headers, loc="upper center", cellLoc="center")
    table.auto_set_font_size(False)
    table.set_fontsize(9)
    table.scale(1.0, 1.35)
    for (row, _), cell in table.get_celld().items():
        if row == 0:
            cell.set_height(cell.get_height() * 1.9)
            cell.set_facecolor("0.9")
            cell.set_text_props(weight="bold")
    return fig


def make_figures(
    log: Mapping[str, Any] | str | os.PathLike[str],
    hops: Sequence[Mapping[str, Any]],
    *,
    title: str | None = None,
) -> dict[str, Figure]:
    """Build the figures (not written): the five time plots and the per-hop table.

    Args:
        log: The run log (see the module docstring for the keys), or the path of its npz.
        hops: One mapping per hop with the keys of :data:`HOP_COLUMNS`.
        title: Optional run name put before every figure's title (e.g. "section 4.1").

    Returns:
        Figures by name: ``forward_velocity``, ``foot_horizontal``, ``foot_vertical``,
        ``angular_momentum``, ``body_angle`` and ``hop_table``.

    Raises:
        ConfigurationError: A key is missing, an array has the wrong shape or holds NaN
            where a value is required, ``t`` decreases, or a hop lacks a column.
    """
    t, phase, panels = _panels(_load(log))
    table = _table_figure(hops, title)
    figures: dict[str, Figure] = {}
    for panel in panels:
        fig = Figure(figsize=(8.0, 3.4), layout="constrained")
        ax = fig.add_subplot()
        _draw_panel(ax, t, phase, panel)
        ax.set_title(panel.title if title is None else f"{title}: {panel.title}")
        figures[panel.name] = fig
    figures["hop_table"] = table
    return figures


def write_figures(
    log: Mapping[str, Any] | str | os.PathLike[str],
    hops: Sequence[Mapping[str, Any]],
    out_dir: str | os.PathLike[str],
    prefix: str = "",
    *,
    title: str | None = None,
) -> list[Path]:
    """Write the paper's figures and the per-hop table as PNG and SVG into ``out_dir``.

    Files are named ``<prefix><figure>.png`` and ``<prefix><figure>.svg`` with the figure
    names of :func:`make_figures`; each is written atomically (temporary file, rename), and
    ``out_dir`` is created if missing.

    Args:
        log: The run log (see the module docstring for the keys), or the path of its npz.
        hops: One mapping per hop with the keys of :data:`HOP_COLUMNS`.
        out_dir: Folder to write into.
        prefix: Prefix of every file name (no path separators).
        title: Optional run name put before every figure's title.

    Returns:
        The files written, PNG and SVG of each figure in turn.

    Raises:
        ConfigurationError: Bad log or hops (see :func:`make_figures`), or a prefix holding
            a path separator.
    """
    if os.sep in prefix or (os.altsep and os.altsep in prefix):
        raise ConfigurationError(f"prefix must be a file-name prefix, got {prefix!r}")
    figures = make_figures(log, hops, title=title)
    out = Path(out_dir)
    written: list[Path] = []
    for name, fig in figures.items():
        for fmt in FORMATS:
            path = out / f"{prefix}{name}.{fmt}"
            # No date and fixed element ids in the SVG: the same run gives the same file.
            metadata = {"Date": None} if fmt == "svg" else None
            with atomic_path(path) as tmp, matplotlib.rc_context({"svg.hashsalt": "pinhop"}):
                fig.savefig(tmp, format=fmt, dpi=PNG_DPI, metadata=metadata)
            written.append(path)
    return written
