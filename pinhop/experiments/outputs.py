"""Write a run's outputs into a folder the user names: log, summary, and plug-in outputs.

pinhop itself writes ``log.npz`` (schema in :mod:`pinhop.sim.log`, plus theta3 and the
planned overlays: :attr:`~pinhop.experiments.paper.ExperimentResult.log_arrays`) and
``summary.json``. Figures and the browser playback belong to the separate ``viz`` package,
which pinhop never imports: viz registers writers under the entry-point group
``pinhop.outputs`` (see ``pyproject.toml``), each a callable
``writer(result, out_dir) -> list[Path]``, and this module calls every writer it finds.
Without viz installed, the log and summary are still written.

Every file is written atomically (temporary file in the same folder, then ``os.replace``),
so a failed run never leaves a half-written file or destroys an earlier one.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from importlib.metadata import entry_points
from pathlib import Path

from pinhop.atomic import write_json_atomic, write_npz_atomic
from pinhop.errors import ConfigurationError
from pinhop.experiments.paper import ExperimentResult

ENTRY_POINT_GROUP = "pinhop.outputs"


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
    arrays = result.log_arrays
    write_npz_atomic(out / "log.npz", arrays)
    written["log"] = [out / "log.npz"]
    written["summary"] = [write_json_atomic(out / "summary.json", result.summary())]
    if plugins:
        for name, writer in output_writers():
            written[name] = list(writer(result, out))
    return written
