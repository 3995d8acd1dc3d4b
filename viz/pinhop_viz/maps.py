"""Feasibility maps: a table of candidate hops seen over two of its input columns.

Each cell of the (x, y) plane shows the best entry over the table's other axes (the one with
the largest smallest-margin): left its margin (green feasible, red infeasible, the 0 contour
the border), right the constraint that binds there (for infeasible cells the first one
violated along the hop, for feasible ones the tightest). Registered for ``pinhop map``
under the entry-point group ``pinhop.maps``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import BoundaryNorm, ListedColormap  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from pinhop.atomic import atomic_path  # noqa: E402
from pinhop.feasibility.constraints import CONSTRAINTS  # noqa: E402
from pinhop.feasibility.table import FeasibilityTable  # noqa: E402

#: Cells per axis when a column has more distinct values (random sweeps).
BINS = 40
_ANGLES = ("theta12", "theta23", "theta3")
_LABELS = {
    "velocity": "forward velocity nu [m/s]",
    "step_length": "step length lambda [m]",
    "step_height": "stepping height delta [m]",
    "clearance_height": "foot clearance target [m]",
    "clearance_time": "clearance time t*/T_fl [-]",
}
_KINDS = ("planning", *CONSTRAINTS)


def _label(name: str) -> str:
    if name.endswith(_ANGLES):
        return f"{name.replace('_', ' ')} [deg]"
    return _LABELS.get(name, name.replace("_", " "))


def _display(name: str, values: np.ndarray) -> np.ndarray:
    return np.degrees(values) if name.endswith(_ANGLES) else values


def _cells(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cell index per row, cell edges)."""
    unique = np.unique(values)
    if unique.size <= 60:
        if unique.size == 1:
            edges = np.array([unique[0] - 0.5, unique[0] + 0.5])
        else:
            mid = 0.5 * (unique[1:] + unique[:-1])
            edges = np.concatenate(([2 * unique[0] - mid[0]], mid, [2 * unique[-1] - mid[-1]]))
        return np.searchsorted(unique, values), edges
    edges = np.linspace(unique[0], unique[-1], BINS + 1)
    return np.clip(np.searchsorted(edges, values, side="right") - 1, 0, BINS - 1), edges


def best_cells(table: FeasibilityTable, x: str, y: str) -> dict[str, np.ndarray]:
    """Per cell of (x, y): the best margin, its binding constraint, the edges.

    ``planned`` is False where no entry of the cell could be planned (grey on the map).
    """
    ix, xe = _cells(table[x])
    iy, ye = _cells(table[y])
    nx, ny = xe.size - 1, ye.size - 1
    margin = np.where(np.isfinite(table["min_margin"]), table["min_margin"], -np.inf)
    flat = iy * nx + ix
    order = np.lexsort((-margin, flat))  # per cell, the largest margin first
    first = np.ones(order.size, dtype=bool)
    first[1:] = flat[order][1:] != flat[order][:-1]
    rows = order[first]
    best = np.full(nx * ny, np.nan)
    kind = np.full(nx * ny, -1)
    planned = np.zeros(nx * ny, dtype=bool)
    best[flat[rows]] = margin[rows]
    planned[flat[rows]] = table["status"][rows] != "planning_failed"
    binding = table["binding"][rows]
    kind[flat[rows]] = [_KINDS.index(b) if b in _KINDS else 0 for b in binding]
    return {"margin": best.reshape(ny, nx), "kind": kind.reshape(ny, nx), "x_edges": xe,
            "y_edges": ye, "planned": planned.reshape(ny, nx)}


def draw_map(table: FeasibilityTable, x: str, y: str) -> plt.Figure:
    """The two-panel figure (margin, binding constraint) over columns ``x`` and ``y``."""
    cells = best_cells(table, x, y)
    xe, ye = _display(x, cells["x_edges"]), _display(y, cells["y_edges"])
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.8), constrained_layout=True)
    margin = cells["margin"]
    shown = np.where(np.isneginf(margin), -1.0, np.clip(margin, -1.0, 1.0))
    # grey: nothing could be planned there
    diverging = plt.get_cmap("RdYlGn").with_extremes(bad=(0.6, 0.6, 0.6, 1.0))
    mesh = ax1.pcolormesh(xe, ye, np.ma.masked_where(~cells["planned"], shown),
                          cmap=diverging, vmin=-1.0, vmax=1.0, shading="flat")
    fig.colorbar(mesh, ax=ax1, label="smallest normalised margin (best over other axes)")
    xc, yc = 0.5 * (xe[1:] + xe[:-1]), 0.5 * (ye[1:] + ye[:-1])
    finite = np.where(cells["planned"] & np.isfinite(shown), shown, -1.0)
    if min(finite.shape) >= 2 and finite.min() < 0.0 < finite.max():
        ax1.contour(xc, yc, finite, levels=[0.0], colors="k", linewidths=1.2)
    ax1.set_title("margin >= 0: feasible (line: border; grey: not plannable)")
    kind = cells["kind"]
    present = sorted({int(k) for k in kind.ravel() if k >= 0})
    colours = plt.get_cmap("tab20")(np.linspace(0, 1, 20))
    palette = [colours[i % 20] for i in range(len(_KINDS))]
    palette[0] = (0.45, 0.45, 0.45, 1.0)  # a planning failure: grey
    cmap = ListedColormap(palette)
    norm = BoundaryNorm(np.arange(-0.5, len(_KINDS) + 0.5), cmap.N)
    ax2.pcolormesh(xe, ye, np.ma.masked_less(kind, 0), cmap=cmap, norm=norm, shading="flat")
    feasible = np.isfinite(margin) & (margin >= 0.0)
    if feasible.any():
        gx, gy = np.meshgrid(xc, yc)
        ax2.plot(gx[feasible], gy[feasible], "k.", markersize=3)
    handles = [Patch(color=palette[k], label=_KINDS[k]) for k in present]
    ax2.legend(handles=handles, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8,
               title="binding constraint")
    ax2.set_title("binding constraint (dots: feasible)")
    for ax in (ax1, ax2):
        ax.set_xlabel(_label(x))
        ax.set_ylabel(_label(y))
    meta = table.metadata
    rows = len(table)
    feasible_rows = int(np.count_nonzero(table["feasible"]))
    fig.suptitle(
        f"feasibility over {x} x {y}: {rows} candidates, {feasible_rows} feasible "
        f"(pinhop {meta.get('pinhop_version', '?')})"
    )
    return fig


def write_map(
    table: FeasibilityTable, x: str, y: str, out_dir: str | Path, name: str | None = None
) -> list[Path]:
    """Draw the map and write it as PNG and SVG into ``out_dir`` (atomically).

    Returns:
        The paths written.
    """
    out_dir = Path(out_dir)
    stem = name or f"feasibility_{x}_{y}"
    fig = draw_map(table, x, y)
    paths = []
    try:
        for suffix in ("png", "svg"):
            path = out_dir / f"{stem}.{suffix}"
            with atomic_path(path) as tmp:
                fig.savefig(tmp, format=suffix, dpi=120)
            paths.append(path)
    finally:
        plt.close(fig)
    return paths


__all__ = ["best_cells", "draw_map", "write_map"]
