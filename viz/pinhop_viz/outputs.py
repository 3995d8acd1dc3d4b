"""pinhop_viz's writers for pinhop runs, registered under the ``pinhop.outputs`` entry points.

pinhop calls them after a run (``pinhop run ...``) without importing pinhop_viz by name.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np

from pinhop.experiments.paper import ExperimentResult
from pinhop_viz.figures import write_figures
from pinhop_viz.meshcat_html import record_html


def _hop_rows(result: ExperimentResult) -> list[dict]:
    return [asdict(hop) for hop in result.hops]


def write_run_figures(result: ExperimentResult, out_dir: Path) -> list[Path]:
    """The paper's figures (2-10) and the per-hop table, PNG and SVG, into ``out_dir``."""
    return write_figures(
        result.log_arrays, _hop_rows(result), Path(out_dir) / "figures",
        title=result.config.name,
    )


def write_run_playback(result: ExperimentResult, out_dir: Path) -> list[Path]:
    """The run as one self-contained Meshcat HTML file, ``playback.html``."""
    log = result.log
    # the footholds the objectives ask for, from the first take-off foot
    start = result.records[0].flight.takeoff_foot if result.records else (0.0, 0.0)
    steps = np.array(
        [(r.objective.step_length, r.objective.step_height) for r in result.records], dtype=float
    ).reshape(-1, 2)
    footholds = np.asarray(start, dtype=float) + np.cumsum(steps, axis=0)
    x_lo, x_hi = float(np.min(log.foot[:, 0])) - 0.5, float(np.max(log.foot[:, 0])) + 0.5
    xs = np.linspace(x_lo, x_hi, 400)
    terrain = result.config.terrain
    profile = (xs, np.array([terrain.height(float(x)) for x in xs]))
    path = record_html(
        result.robot,
        log.t,
        log.q,
        Path(out_dir) / "playback.html",
        footholds=footholds,
        cog_path=log.com,
        terrain_profile=profile,
        phase=log.phase,
    )
    return [path]
