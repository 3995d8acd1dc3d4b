"""Write a run's outputs into a folder the user names: log, plug-in outputs, then summary.

pinhop itself writes ``log.npz`` (schema in :mod:`pinhop.sim.log`, plus theta3 and the
planned overlays: :attr:`~pinhop.experiments.paper.ExperimentResult.log_arrays`) and
``summary.json``. Figures and the browser playback belong to the separate ``viz`` package,
which pinhop never imports: viz registers writers under the entry-point group
``pinhop.outputs`` (see ``pyproject.toml``), each a callable
``writer(result, out_dir) -> list[Path]``, and this module calls every writer it finds.
Without viz installed, the log and summary are still written.

Every file is written atomically (temporary file in the same folder, then ``os.replace``),
so a failed run never leaves a half-written file or destroys an earlier one.
``summary.json`` comes last and lists the outputs that exist (``outputs``, relative paths);
an interruption (``KeyboardInterrupt``, e.g. a signal) while the outputs are written stops
the writing, removes the temporary file, still writes the summary (``completed: false``,
``stopped`` naming the output interrupted, ``outputs_missing``) and is raised again.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from importlib.metadata import entry_points
from pathlib import Path

from pinhop.atomic import TMP_PREFIX, write_json_atomic
from pinhop.errors import ConfigurationError
from pinhop.experiments.paper import ExperimentResult

ENTRY_POINT_GROUP = "pinhop.outputs"


def output_writers() -> list[tuple[str, Callable[[ExperimentResult, Path], list[Path]]]]:
    """The writers registered under :data:`ENTRY_POINT_GROUP`, by name."""
    found = []
    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        found.append((ep.name, ep.load()))
    return found


def _files(out: Path) -> set[Path]:
    return {p for p in out.rglob("*") if p.is_file() and not p.name.startswith(TMP_PREFIX)}


def write_outputs(
    result: ExperimentResult,
    out_dir: str | os.PathLike[str],
    plugins: bool = True,
    on_phase: Callable[[str], None] | None = None,
) -> dict[str, list[Path]]:
    """Write the run's log, (with ``plugins``) figures and playback, then its summary.

    Args:
        result: A finished, failed or stopped run (its log is written up to its end).
        out_dir: Folder to write into; created if missing.
        plugins: Also call the writers registered by other packages (viz).
        on_phase: Called with "log", each plug-in's name and "summary" before each is
            written (the CLI uses it to know what a signal interrupts).

    Returns:
        The files written, grouped by writer ("log", plug-in names, then "summary").

    Raises:
        ConfigurationError: ``out_dir`` exists and is not a folder.
        KeyboardInterrupt: Re-raised after the summary when the writing was interrupted.
        Exception: The first output writer's error, re-raised after the other outputs and
            the summary (``outputs_failed``) were written.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigurationError(f"output folder {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, list[Path]] = {}
    steps: list[tuple[str, Callable[[], list[Path]]]] = [
        ("log", lambda: [result.write_log(out / "log.npz")]),
    ]
    if plugins:
        for name, writer in output_writers():
            steps.append((name, lambda writer=writer: list(writer(result, out))))
    interrupted: tuple[str, BaseException] | None = None
    failed: dict[str, Exception] = {}
    missing: list[str] = []
    for name, step in steps:
        if interrupted is not None:
            missing.append(name)
            continue
        before = _files(out)
        try:
            if on_phase is not None:
                on_phase(name)
            written[name] = step()
        except (KeyboardInterrupt, Exception) as exc:
            if isinstance(exc, KeyboardInterrupt):
                interrupted = (name, exc)
            else:  # the other outputs and the summary are still written, then it is raised
                failed[name] = exc
            missing.append(name)
            partial = sorted(_files(out) - before)
            if partial:
                written[f"{name} (incomplete)"] = partial
    summary = result.summary()
    if interrupted is not None:
        summary["completed"] = False
        summary["stopped"] = {
            **(summary.get("stopped") or {}),
            "reason": (summary.get("stopped") or {}).get("reason", "interrupted"),
            "interrupted_output": interrupted[0],
        }
    summary["outputs"] = {
        name: [str(p.relative_to(out)) for p in paths] for name, paths in written.items()
    }
    summary["outputs_missing"] = missing
    if failed:
        summary["completed"] = False
        summary["outputs_failed"] = {name: f"{type(e).__name__}: {e}" for name, e in failed.items()}
    if on_phase is not None:
        on_phase("summary")
    written["summary"] = [write_json_atomic(out / "summary.json", summary)]
    if interrupted is not None:
        raise interrupted[1]
    if failed:
        raise next(iter(failed.values()))
    return written
