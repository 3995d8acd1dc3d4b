"""Write a run's outputs into a folder the user names: log, summary, and plug-in outputs.

pinhop itself writes ``log.npz`` (schema in :mod:`pinhop.sim.log`, plus the planned overlays
of :func:`pinhop.experiments.paper.planned_arrays`) and ``summary.json``. Figures and the
browser playback belong to the separate ``viz`` package, which pinhop never imports: viz
registers writers under the entry-point group ``pinhop.outputs`` (see ``pyproject.toml``),
each a callable ``writer(result, out_dir) -> list[Path]``, and this module calls every
writer it finds. Without viz installed, the log and summary are still written.

Every file is written atomically (temporary file in the same folder, then ``os.replace``),
so a failed run never leaves a half-written file or destroys an earlier one.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np

from pinhop.errors import ConfigurationError
from pinhop.experiments.paper import ExperimentResult, planned_arrays

ENTRY_POINT_GROUP = "pinhop.outputs"


def write_json_atomic(data: object, path: Path) -> Path:
    """Write ``data`` as indented JSON to ``path`` atomically."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as handle:
            json.dump(data, handle, indent=2, allow_nan=False)
            handle.write("\n")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def run_log_arrays(result: ExperimentResult) -> dict[str, np.ndarray]:
    """The simulation log's arrays plus theta3 and the planned overlays (same length)."""
    arrays = result.log.to_arrays()
    q = result.log.q
    arrays["theta3"] = np.arctan2(q[:, 3], q[:, 2]) + q[:, 4] + q[:, 5]
    arrays.update(planned_arrays(result.log, result.records))
    return arrays


def output_writers() -> list[tuple[str, Callable[[ExperimentResult, Path], list[Path]]]]:
    """The writers registered under :data:`ENTRY_POINT_GROUP`, by name."""
    found = []
    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        found.append((ep.name, ep.load()))
    return found


def write_outputs(
    result: ExperimentResult, out_dir: str | os.PathLike[str], plugins: bool = True
) -> dict[str, list[Path]]:
    """Write the run's log, summary and (with ``plugins``) figures and playback.

    Args:
        result: A finished or failed run (a failed run's log is written up to the failure).
        out_dir: Folder to write into; created if missing.
        plugins: Also call the writers registered by other packages (viz).

    Returns:
        The files written, grouped by writer ("log", "summary", then plug-in names).

    Raises:
        ConfigurationError: ``out_dir`` exists and is not a folder.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigurationError(f"output folder {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, list[Path]] = {}
    arrays = run_log_arrays(result)
    fd, tmp = tempfile.mkstemp(dir=out, prefix=".log.npz.", suffix=".tmp")
    os.close(fd)
    try:
        with open(tmp, "wb") as handle:
            np.savez_compressed(handle, **arrays)
        os.replace(tmp, out / "log.npz")
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    written["log"] = [out / "log.npz"]
    written["summary"] = [write_json_atomic(result.summary(), out / "summary.json")]
    if plugins:
        for name, writer in output_writers():
            written[name] = list(writer(result, out))
    return written
