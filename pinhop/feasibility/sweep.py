"""Sweeps: evaluate a grid or a seeded random sample of candidate hops, in chunks, in parallel.

What a sweep evaluates is a :class:`SweepSpec` (:mod:`.sweep_spec`, with its TOML format).

Execution: the candidates are cut into chunks of ``chunk_size`` (chunk c holds rows
c * chunk_size ...), each chunk is evaluated by one task and saved as its own Parquet file
in ``<out>.chunks/`` the moment it comes back; at the end the chunks are joined into
``<out>`` (written atomically, with the sweep's settings and pinhop's version in its
metadata) and the chunk folder is removed. An interrupted sweep (Ctrl-C, a killed job)
leaves the finished chunks; running the same sweep again evaluates only the missing ones.
Chunks are the unit of work of every executor (serial, a local process pool, a Dask
cluster) and their content does not depend on which one ran them: the tables are
identical row for row.

The parts: :mod:`.sweep_spec` (the spec), :mod:`.chunks` (the chunk store),
:mod:`.executors` (serial, process pool, Dask; :func:`run_chunk`) and, here,
:func:`run_sweep`, which drives them; this module re-exports their public names.
"""

from __future__ import annotations

# the former single module's names stay importable from here (noqa: F401)
import json
import os
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pinhop.errors import ConfigurationError
from pinhop.feasibility.chunks import (
    _chunk_path,  # noqa: F401
    chunk_folder,
    finished_chunks,
    join_chunks,
    open_store,
    remove_store,
    save_chunk,
)
from pinhop.feasibility.constraints import CONSTRAINTS, FeasibilityLimits
from pinhop.feasibility.evaluation import (  # noqa: F401
    INPUT_COLUMNS,
    Candidate,
    Evaluator,
    candidate_columns,
)
from pinhop.feasibility.executors import (
    _THREAD_VARIABLES,  # noqa: F401
    _WORKER,  # noqa: F401
    CPU_KEY,
    _Dask,  # noqa: F401
    _evaluator,  # noqa: F401
    _ignore_sigint,  # noqa: F401
    _ignore_sigint_ok,  # noqa: F401
    _limits,
    _ProcessPool,  # noqa: F401
    _serial,
    run_chunk,
)
from pinhop.feasibility.sweep_spec import (
    _ANGLE,  # noqa: F401
    _LENGTH,  # noqa: F401
    _LIMIT_KEYS,  # noqa: F401
    _UNITS,  # noqa: F401
    DEFAULT_CHUNK_SIZE,
    Axis,
    SweepSpec,
    _convert,  # noqa: F401
    _paper_hop,  # noqa: F401
)
from pinhop.feasibility.table import SCHEMA_VERSION, write_parquet
from pinhop.model.robot import load_robot


class SweepInterrupted(KeyboardInterrupt):
    """The sweep was interrupted; the finished chunks are kept for a resume.

    Attributes:
        done: Chunks saved (this run and before).
        total: Chunks of the sweep.
        folder: The chunk folder.
    """

    def __init__(self, done: int, total: int, folder: Path) -> None:
        super().__init__(
            f"interrupted: {done} of {total} chunks saved in {folder}; run the same sweep "
            "again to resume"
        )
        self.done, self.total, self.folder = done, total, folder


@dataclass(frozen=True)
class SweepReport:
    """What a sweep run did.

    Attributes:
        path: The table written.
        rows: Its rows.
        chunks_computed: Chunks evaluated by this run.
        chunks_reused: Chunks found finished from an earlier run.
        seconds: Wall time of the evaluation [s].
        feasible: Rows feasible.
        cpu_seconds: CPU time the chunks took in their workers [s] (this run's).
    """

    path: Path
    rows: int
    chunks_computed: int
    chunks_reused: int
    seconds: float
    feasible: int
    cpu_seconds: float = 0.0


@dataclass
class _Run:
    """The state of one run of a sweep: where its chunks go and which are done."""

    spec: SweepSpec
    settings: dict
    folder: Path
    created: bool
    done: set[int]
    pending: list[int]


def _open_run(spec: SweepSpec, out: Path) -> tuple[_Run, FeasibilityLimits]:
    """Check the output and the limits, open the chunk store, find the missing chunks."""
    if out.suffix != ".parquet":
        raise ConfigurationError(f"--out {out}: the table is a Parquet file, name it *.parquet")
    settings = spec.to_dict()
    # resolve the limits once here: a bad value fails before any worker starts
    robot = load_robot(spec.urdf)
    limits = _limits(robot, spec.limits)
    folder = chunk_folder(out)
    created = open_store(folder, spec.digest(), settings)
    total = spec.chunk_count
    done = finished_chunks(folder, total)
    pending = [c for c in range(total) if c not in done]
    return _Run(spec, settings, folder, created, done, pending), limits


def _progress_bar(run: _Run, progress: bool | None) -> Any:
    """A progress bar over the candidates, the reused chunks already counted."""
    spec = run.spec
    show = sys.stderr.isatty() if progress is None else progress
    from tqdm import tqdm

    bar = tqdm(total=spec.size, unit="hop", disable=not show, desc="sweep", smoothing=0.1)
    bar.update(sum(min(spec.chunk_size, spec.size - c * spec.chunk_size) for c in run.done))
    return bar


def _start(run: _Run, n_workers: int, scheduler: Any) -> tuple[Any, Iterable[tuple[int, dict]]]:
    """The executor for this run (None: in this process) and its stream of finished chunks."""
    task = run_chunk  # looked up now: tests count the chunks through this module's name
    pending = run.pending
    if scheduler is not None:
        executor: Any = _Dask(scheduler)
        return executor, executor.run(run.settings, pending, task)
    if n_workers == 1 or len(pending) <= 1:
        return None, _serial(run.settings, pending, task)
    executor = _ProcessPool(min(n_workers, len(pending)))
    return executor, executor.run(run.settings, pending, task)


def _compute(run: _Run, n_workers: int, scheduler: Any, bar: Any,
             on_chunk: Callable[[int], None] | None) -> tuple[int, float]:
    """Evaluate the missing chunks, saving each as it comes back.

    Returns:
        The chunks computed and the CPU seconds they took in their workers.

    Raises:
        SweepInterrupted: On Ctrl-C.
    """
    executor: Any = None
    computed = 0
    cpu = 0.0
    try:
        executor, results = _start(run, n_workers, scheduler)
        for c, columns in results:
            save_chunk(run.folder, c, columns)
            computed += 1
            cpu += float(columns[CPU_KEY][0])
            run.done.add(c)
            bar.update(columns["index"].size)
            if on_chunk is not None:
                on_chunk(c)
    except KeyboardInterrupt:
        raise SweepInterrupted(len(run.done), run.spec.chunk_count, run.folder) from None
    except Exception:
        if run.created and not run.done:  # nothing to resume: leave no empty folder behind
            remove_store(run.folder, ignore_errors=True)
        raise
    finally:
        if executor is not None:
            executor.close()
        bar.close()
    return computed, cpu


def _write_table(run: _Run, out: Path, limits: FeasibilityLimits) -> Any:
    """Join the chunks into the table at ``out`` (atomically, with its metadata)."""
    from pinhop.version import __version__

    table = join_chunks(run.folder, run.spec.chunk_count)
    metadata = {
        "pinhop_version": __version__,
        "schema_version": SCHEMA_VERSION,
        "sweep": run.settings,
        "limits": limits.as_dict(),
        "constraints": list(CONSTRAINTS),
        "rows": table.num_rows,
    }
    table = table.replace_schema_metadata({b"pinhop": json.dumps(metadata).encode()})
    write_parquet(out, table)
    remove_store(run.folder)
    return table


def run_sweep(
    spec: SweepSpec,
    out: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: Any = None,
    progress: bool | None = None,
    on_chunk: Callable[[int], None] | None = None,
) -> SweepReport:
    """Run a sweep and write its table (see the module docstring).

    Args:
        spec: The sweep.
        out: The Parquet file to write.
        workers: Local processes (None: all cores; 1: in this process).
        scheduler: A Dask scheduler address (``"tcp://host:8786"``) or a
            ``distributed.Client``; overrides ``workers``.
        progress: Show a progress bar (None: when stderr is a terminal).
        on_chunk: Called with each chunk number after it is saved (tests, monitoring).

    Returns:
        The report.

    Raises:
        SweepInterrupted: On Ctrl-C; the finished chunks stay for a resume.
        ConfigurationError: A chunk folder of another sweep is in the way, bad settings.
    """
    out = Path(out)
    run, limits = _open_run(spec, out)
    reused = len(run.done)
    bar = _progress_bar(run, progress)
    n_workers = (os.cpu_count() or 1) if workers is None else workers
    if n_workers < 1:
        bar.close()
        raise ConfigurationError(f"workers must be at least 1, got {workers}")
    start = time.perf_counter()
    computed, cpu = _compute(run, n_workers, scheduler, bar, on_chunk)
    seconds = time.perf_counter() - start
    table = _write_table(run, out, limits)
    feasible = int(np.count_nonzero(table.column("feasible").to_numpy()))
    return SweepReport(out, table.num_rows, computed, reused, seconds, feasible, cpu)


__all__ = [
    "CPU_KEY",
    "DEFAULT_CHUNK_SIZE",
    "Axis",
    "SweepInterrupted",
    "SweepReport",
    "SweepSpec",
    "chunk_folder",
    "run_chunk",
    "run_sweep",
]

