"""Sweeps: evaluate a grid or a seeded random sample of candidate hops, in chunks, in parallel.

A sweep is described by a small TOML file (or :class:`SweepSpec` in Python)::

    mode = "grid"            # or "random" (uniform in each range, seeded)
    samples = 100000         # random mode: how many candidates
    seed = 42                # random mode
    chunk_size = 1024        # candidates per task (default 1024)

    [axes.velocity]          # grid: a range with a count, or explicit values
    range = [0.6, 1.6]
    count = 11
    unit = "m/s"
    [axes.takeoff_theta12]
    values = [38, 42, 46]
    unit = "deg"

    [fixed]                  # inputs that do not vary (default: section 4.1's hop)
    touchdown_theta3 = { value = 80, unit = "deg" }

    [limits]                 # checked against (default: the robot's, see constraints.py)
    friction = 0.8

Axis and fixed names are the table's input columns (:data:`INPUT_COLUMNS`); units are
converted to SI at this edge (angles "deg" or "rad", lengths "m", "cm", "mm", ...).

Execution: the candidates are cut into chunks of ``chunk_size`` (chunk c holds rows
c * chunk_size ...), each chunk is evaluated by one task and saved as its own Parquet file
in ``<out>.chunks/`` the moment it comes back; at the end the chunks are joined into
``<out>`` (written atomically, with the sweep's settings and pinhop's version in its
metadata) and the chunk folder is removed. An interrupted sweep (Ctrl-C, a killed job)
leaves the finished chunks; running the same sweep again evaluates only the missing ones.
Chunks are the unit of work of every executor (serial, a local process pool, a Dask
cluster) and their content does not depend on which one ran them: the tables are
identical row for row.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import signal
import sys
import threading
import time
import tomllib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pinhop.errors import ConfigurationError
from pinhop.feasibility.constraints import CONSTRAINTS, FeasibilityLimits
from pinhop.feasibility.evaluation import INPUT_COLUMNS, Candidate, Evaluator, candidate_columns
from pinhop.feasibility.table import SCHEMA_VERSION, read_arrow, to_arrow, write_parquet
from pinhop.model.robot import load_robot
from pinhop.planning.sequence import HopSpec

#: Candidates per chunk by default: ~0.3-1 s of work, so that sending a task and its
#: result (~0.5 MB) costs well under 1 % of it.
DEFAULT_CHUNK_SIZE = 1024

_ANGLE = {"rad": 1.0, "deg": math.pi / 180.0}
_LENGTH = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
_UNITS: dict[str, tuple[str, dict[str, float]]] = {
    "velocity": ("m/s", {"m/s": 1.0}),
    "step_length": ("m", _LENGTH),
    "step_height": ("m", _LENGTH),
    **{
        f"{w}_theta{j}": ("rad", _ANGLE)
        for w in ("takeoff", "touchdown")
        for j in ("12", "23", "3")
    },
    "foot_xdot": ("m/s", {"m/s": 1.0}),
    "foot_ydot": ("m/s", {"m/s": 1.0}),
    "foot_xddot": ("m/s^2", {"m/s^2": 1.0}),
    "foot_yddot": ("m/s^2", {"m/s^2": 1.0, "g": 9.81}),
    "clearance_height": ("m", _LENGTH),
    "clearance_time": ("-", {"-": 1.0}),
    "previous_velocity": ("m/s", {"m/s": 1.0}),
    "previous_step_length": ("m", _LENGTH),
    "previous_step_height": ("m", _LENGTH),
}
_LIMIT_KEYS = ("friction", "ground_tolerance", "edge_setback")


def _convert(name: str, value: Any, unit: str | None, where: str) -> float:
    if name not in _UNITS:
        raise ConfigurationError(
            f"{where}: unknown input {name!r}; known: {', '.join(INPUT_COLUMNS)}"
        )
    si, table = _UNITS[name]
    unit = si if unit is None else unit
    if unit not in table:
        raise ConfigurationError(
            f"{where}: unit {unit!r} does not fit {name} (use one of {', '.join(table)})"
        )
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigurationError(f"{where}: {name} needs finite numbers, got {value!r}")
    return float(value) * table[unit]


@dataclass(frozen=True)
class Axis:
    """One swept input.

    Attributes:
        name: An input column name.
        values: Grid values in SI units (grid mode).
        low: Lower end of the range in SI units (random mode).
        high: Upper end (random mode).
    """

    name: str
    values: tuple[float, ...] = ()
    low: float = math.nan
    high: float = math.nan


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep evaluates.

    Attributes:
        axes: The swept inputs, in order (grid rows are in C order over them).
        mode: "grid" or "random".
        samples: Random mode: number of candidates.
        seed: Random mode: seed (chunk c draws from ``default_rng([seed, c])``).
        chunk_size: Candidates per chunk.
        fixed: Values of the inputs that are not swept (SI units); the others default to
            section 4.1's hop.
        limits: Overrides of :class:`FeasibilityLimits` (friction, ground_tolerance,
            edge_setback).
        urdf: The robot description (None: the shipped one).
    """

    axes: tuple[Axis, ...]
    mode: str = "grid"
    samples: int = 0
    seed: int = 0
    chunk_size: int = DEFAULT_CHUNK_SIZE
    fixed: dict[str, float] = field(default_factory=dict)
    limits: dict[str, float] = field(default_factory=dict)
    urdf: str | None = None

    def __post_init__(self) -> None:
        """Validate."""
        if self.mode not in ("grid", "random"):
            raise ConfigurationError(f"sweep mode must be 'grid' or 'random', got {self.mode!r}")
        if not self.axes:
            raise ConfigurationError("a sweep needs at least one axis")
        names = [a.name for a in self.axes]
        if len(set(names)) != len(names):
            raise ConfigurationError(f"sweep axes repeat a name: {names}")
        for axis in self.axes:
            if axis.name not in INPUT_COLUMNS:
                raise ConfigurationError(f"unknown sweep axis {axis.name!r}")
            if self.mode == "grid" and not axis.values:
                raise ConfigurationError(f"grid axis {axis.name} needs values or range + count")
            if self.mode == "random" and not (axis.low <= axis.high):
                raise ConfigurationError(f"random axis {axis.name} needs a range [low, high]")
        both = set(names) & set(self.fixed)
        if both:
            raise ConfigurationError(f"inputs both swept and fixed: {', '.join(sorted(both))}")
        if self.mode == "random" and not (isinstance(self.samples, int) and self.samples > 0):
            raise ConfigurationError(f"random sweeps need samples > 0, got {self.samples!r}")
        if not (isinstance(self.chunk_size, int) and self.chunk_size > 0):
            raise ConfigurationError(
                f"chunk_size must be a positive integer, got {self.chunk_size!r}"
            )
        unknown = set(self.limits) - set(_LIMIT_KEYS)
        if unknown:
            raise ConfigurationError(
                f"unknown [limits] key(s) {', '.join(sorted(unknown))}; "
                f"known: {', '.join(_LIMIT_KEYS)}"
            )

    # -- construction ----------------------------------------------------------------------

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> SweepSpec:
        """Parse a sweep file (see the module docstring)."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except OSError as exc:
            raise ConfigurationError(f"cannot read {path}: {exc.strerror}") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigurationError(f"{path} is not valid TOML: {exc}") from None
        urdf = data.get("urdf")
        if isinstance(urdf, str) and not Path(urdf).is_absolute():
            data["urdf"] = str((path.parent / urdf).resolve())  # relative to the sweep file
        return cls.from_dict(data, where=str(path))

    @classmethod
    def from_dict(cls, data: dict, where: str = "sweep") -> SweepSpec:
        """Parse the TOML's content (units converted to SI)."""
        known = {"mode", "samples", "seed", "chunk_size", "axes", "fixed", "limits", "urdf"}
        unknown = set(data) - known
        if unknown:
            raise ConfigurationError(
                f"{where}: unknown key(s) {', '.join(sorted(unknown))}; "
                f"known: {', '.join(sorted(known))}"
            )
        mode = data.get("mode", "grid")
        axes = []
        for name, item in (data.get("axes") or {}).items():
            at = f"{where}: axes.{name}"
            if not isinstance(item, dict):
                raise ConfigurationError(f"{at} must be a table (range/count/values/unit)")
            extra = set(item) - {"range", "count", "values", "unit"}
            if extra:
                raise ConfigurationError(f"{at}: unknown key(s) {', '.join(sorted(extra))}")
            unit = item.get("unit")
            if "values" in item:
                raw = item["values"]
                if not isinstance(raw, list) or not raw:
                    raise ConfigurationError(f"{at}.values must be a non-empty list")
                values = tuple(_convert(name, v, unit, at) for v in raw)
                axes.append(Axis(name, values, min(values), max(values)))
                continue
            rng = item.get("range")
            if not (isinstance(rng, list) and len(rng) == 2):
                raise ConfigurationError(f"{at} needs range = [low, high] or values = [...]")
            low, high = (_convert(name, v, unit, at) for v in rng)
            if not low <= high:
                raise ConfigurationError(f"{at}: range low {rng[0]} > high {rng[1]}")
            if mode == "grid":
                count = item.get("count")
                if not (isinstance(count, int) and not isinstance(count, bool) and count >= 1):
                    raise ConfigurationError(f"{at}: a grid range needs count >= 1, got {count!r}")
                values = tuple(np.linspace(low, high, count).tolist()) if count > 1 else (low,)
                axes.append(Axis(name, values, low, high))
            else:
                axes.append(Axis(name, (), low, high))
        fixed = {}
        for name, item in (data.get("fixed") or {}).items():
            at = f"{where}: fixed.{name}"
            if isinstance(item, dict):
                fixed[name] = _convert(name, item.get("value"), item.get("unit"), at)
            else:
                fixed[name] = _convert(name, item, None, at)
        limits = {}
        for name, value in (data.get("limits") or {}).items():
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigurationError(f"{where}: limits.{name} must be a number")
            limits[name] = float(value)
        return cls(
            axes=tuple(axes),
            mode=mode,
            samples=int(data.get("samples", 0)),
            seed=int(data.get("seed", 0)),
            chunk_size=int(data.get("chunk_size", DEFAULT_CHUNK_SIZE)),
            fixed=fixed,
            limits=limits,
            urdf=data.get("urdf"),
        )

    def to_dict(self) -> dict:
        """JSON-ready settings (SI units), stored in the table's metadata."""
        return {
            "mode": self.mode,
            "samples": self.samples,
            "seed": self.seed,
            "chunk_size": self.chunk_size,
            "axes": [
                {"name": a.name, "values": list(a.values), "low": a.low, "high": a.high}
                if self.mode == "grid" else {"name": a.name, "low": a.low, "high": a.high}
                for a in self.axes
            ],
            "fixed": dict(self.fixed),
            "limits": dict(self.limits),
            "urdf": self.urdf,
        }

    @classmethod
    def from_settings(cls, data: dict) -> SweepSpec:
        """The inverse of :meth:`to_dict`."""
        axes = tuple(
            Axis(a["name"], tuple(a.get("values", ())), a["low"], a["high"]) for a in data["axes"]
        )
        return cls(axes, data["mode"], data["samples"], data["seed"], data["chunk_size"],
                   dict(data["fixed"]), dict(data["limits"]), data.get("urdf"))

    # -- rows ------------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, ...]:
        """Grid shape (grid mode)."""
        return tuple(len(a.values) for a in self.axes)

    @property
    def size(self) -> int:
        """Number of candidates."""
        return int(np.prod(self.shape)) if self.mode == "grid" else self.samples

    @property
    def chunk_count(self) -> int:
        """Number of chunks."""
        return -(-self.size // self.chunk_size)

    def chunk_columns(self, chunk: int, gravity: float = 9.81) -> dict[str, np.ndarray]:
        """The input columns (and ``index``) of chunk ``chunk``."""
        if not 0 <= chunk < self.chunk_count:
            raise ConfigurationError(f"chunk {chunk} out of range 0..{self.chunk_count - 1}")
        lo = chunk * self.chunk_size
        hi = min(lo + self.chunk_size, self.size)
        index = np.arange(lo, hi, dtype=np.int64)
        base = candidate_columns([Candidate.from_spec(_paper_hop())], gravity)
        cols = {k: np.repeat(v, index.size) for k, v in base.items()}
        for name, value in self.fixed.items():
            cols[name] = np.full(index.size, value)
        if self.mode == "grid":
            where = np.unravel_index(index, self.shape)
            for axis, k in zip(self.axes, where, strict=True):
                cols[axis.name] = np.asarray(axis.values, dtype=float)[k]
        else:
            rng = np.random.default_rng([self.seed, chunk])
            draws = rng.random((index.size, len(self.axes)))
            for j, axis in enumerate(self.axes):
                cols[axis.name] = axis.low + (axis.high - axis.low) * draws[:, j]
        cols["index"] = index
        return cols

    def digest(self) -> str:
        """A short hash of the settings (a chunk folder belongs to one sweep)."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]


def _paper_hop() -> HopSpec:
    from pinhop.planning.flight import PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN

    return HopSpec(PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN)


# ---------------------------------------------------------------------------------------------
# Workers: one evaluator per process, built at the first chunk and reused


#: One evaluator per worker thread (a Dask worker may run several threads; an Evaluator
#: holds Pinocchio data and scratch arrays, so threads never share one).
_WORKER = threading.local()
CPU_KEY = "_cpu_seconds"


def _evaluator(settings: dict) -> Evaluator:
    key = json.dumps({"limits": settings["limits"], "urdf": settings.get("urdf")}, sort_keys=True)
    cache: dict[str, Evaluator] = getattr(_WORKER, "cache", None) or {}
    _WORKER.cache = cache
    ev = cache.get(key)
    if ev is None:
        robot = load_robot(settings.get("urdf"))
        limits = _limits(robot, settings["limits"])
        ev = cache[key] = Evaluator(robot, limits)
    return ev


def _limits(robot: Any, overrides: dict[str, float]) -> FeasibilityLimits:
    base = FeasibilityLimits.from_robot(robot)
    return FeasibilityLimits.from_robot(
        robot,
        friction=overrides.get("friction", base.friction),
        ground_tolerance=overrides.get("ground_tolerance", base.ground_tolerance),
        edge_setback=overrides.get("edge_setback", base.edge_setback),
    )


def run_chunk(settings: dict, chunk: int) -> dict[str, np.ndarray]:
    """Evaluate chunk ``chunk`` of the sweep with settings ``settings`` (a task).

    Args:
        settings: :meth:`SweepSpec.to_dict`.
        chunk: Chunk number.

    Returns:
        The chunk's table columns.
    """
    start = time.process_time()
    spec = SweepSpec.from_settings(settings)
    ev = _evaluator(settings)
    cols = spec.chunk_columns(chunk, ev.params.gravity)
    index = cols.pop("index")
    out = ev.evaluate_columns(cols)
    out["index"] = index
    # not a table column: the worker's CPU time, for the report (bench/sweep.py)
    out[CPU_KEY] = np.array([time.process_time() - start])
    return out


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _ignore_sigint_ok(_: int) -> bool:
    """A no-op task: starting the workers."""
    return True


_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


# ---------------------------------------------------------------------------------------------
# Executors: each yields (chunk, columns) as chunks finish


def _serial(settings: dict, chunks: list[int]) -> Iterable[tuple[int, dict]]:
    for c in chunks:
        yield c, run_chunk(settings, c)


class _ProcessPool:
    def __init__(self, workers: int) -> None:
        import concurrent.futures as cf
        import multiprocessing as mp

        method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        ctx = mp.get_context(method)
        if method == "forkserver":
            ctx.set_forkserver_preload(["pinhop.feasibility.sweep"])
        self._cf = cf
        # one BLAS/OpenMP thread per worker (the workers are the parallelism): the variables
        # are read when numpy loads in the new processes, so they are set around their start
        saved = {name: os.environ.get(name) for name in _THREAD_VARIABLES}
        os.environ.update(dict.fromkeys(_THREAD_VARIABLES, "1"))
        try:
            self.pool = cf.ProcessPoolExecutor(
                workers, mp_context=ctx, initializer=_ignore_sigint
            )
            # start the workers now, while the variables hold
            list(self.pool.map(_ignore_sigint_ok, range(workers)))
        finally:
            for name, value in saved.items():
                if value is None:
                    os.environ.pop(name, None)
                else:
                    os.environ[name] = value

    def run(self, settings: dict, chunks: list[int]) -> Iterable[tuple[int, dict]]:
        futures = {self.pool.submit(run_chunk, settings, c): c for c in chunks}
        for fut in self._cf.as_completed(futures):
            yield futures[fut], fut.result()

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


class _Dask:
    def __init__(self, scheduler: Any) -> None:
        try:
            import distributed
        except ModuleNotFoundError:
            raise ConfigurationError(
                "--scheduler needs dask.distributed: pip install 'pinhop[cluster]'"
            ) from None
        self._distributed = distributed
        self._own = isinstance(scheduler, str)
        try:
            self.client = distributed.Client(scheduler, timeout="10s") if self._own else scheduler
        except (OSError, TimeoutError) as exc:
            raise ConfigurationError(
                f"cannot reach the Dask scheduler {scheduler}: {exc}"
            ) from None
        self.futures: list[Any] = []

    def run(self, settings: dict, chunks: list[int]) -> Iterable[tuple[int, dict]]:
        # pure=False: a chunk is a task of its own even if an identical one ran before
        self.futures = [self.client.submit(run_chunk, settings, c, pure=False) for c in chunks]
        index = {f.key: c for f, c in zip(self.futures, chunks, strict=True)}
        for fut in self._distributed.as_completed(self.futures):
            yield index[fut.key], fut.result()

    def close(self) -> None:
        if self.futures:
            self.client.cancel(self.futures)
        if self._own:
            self.client.close()


# ---------------------------------------------------------------------------------------------
# The driver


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


def chunk_folder(out: str | os.PathLike[str]) -> Path:
    """The folder holding a sweep's finished chunks until its table is written."""
    out = Path(out)
    return out.with_name(out.name + ".chunks")


def _chunk_path(folder: Path, chunk: int) -> Path:
    return folder / f"chunk-{chunk:07d}.parquet"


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
    from pinhop.version import __version__

    out = Path(out)
    if out.suffix != ".parquet":
        raise ConfigurationError(f"--out {out}: the table is a Parquet file, name it *.parquet")
    settings = spec.to_dict()
    # resolve the limits once here: a bad value fails before any worker starts
    robot = load_robot(spec.urdf)
    limits = _limits(robot, spec.limits)
    folder = chunk_folder(out)
    manifest = folder / "sweep.json"
    digest = spec.digest()
    created = not folder.exists()
    if folder.exists():
        try:
            found = json.loads(manifest.read_text()).get("digest")
        except (OSError, ValueError):
            found = None
        if found != digest:
            raise ConfigurationError(
                f"{folder} holds the chunks of another sweep; delete it or choose another --out"
            )
    else:
        folder.mkdir(parents=True)
        from pinhop.atomic import write_json_atomic

        write_json_atomic(manifest, {"digest": digest, "sweep": settings})
    total = spec.chunk_count
    done = {c for c in range(total) if _chunk_path(folder, c).is_file()}
    pending = [c for c in range(total) if c not in done]
    reused = len(done)
    show = sys.stderr.isatty() if progress is None else progress
    from tqdm import tqdm

    bar = tqdm(total=spec.size, unit="hop", disable=not show, desc="sweep", smoothing=0.1)
    bar.update(sum(min(spec.chunk_size, spec.size - c * spec.chunk_size) for c in done))
    cores = os.cpu_count() or 1
    n_workers = cores if workers is None else workers
    if n_workers < 1:
        raise ConfigurationError(f"workers must be at least 1, got {workers}")
    executor: Any = None
    start = time.perf_counter()
    computed = 0
    cpu = 0.0
    try:
        if scheduler is not None:
            executor = _Dask(scheduler)
            results = executor.run(settings, pending)
        elif n_workers == 1 or len(pending) <= 1:
            results = _serial(settings, pending)
        else:
            executor = _ProcessPool(min(n_workers, len(pending)))
            results = executor.run(settings, pending)
        for c, columns in results:
            write_parquet(_chunk_path(folder, c), to_arrow(columns))
            computed += 1
            cpu += float(columns[CPU_KEY][0])
            done.add(c)
            bar.update(columns["index"].size)
            if on_chunk is not None:
                on_chunk(c)
    except KeyboardInterrupt:
        raise SweepInterrupted(len(done), total, folder) from None
    except Exception:
        if created and not done:  # nothing to resume: leave no empty folder behind
            shutil.rmtree(folder, ignore_errors=True)
        raise
    finally:
        if executor is not None:
            executor.close()
        bar.close()
    seconds = time.perf_counter() - start

    import pyarrow as pa

    parts = [read_arrow(_chunk_path(folder, c)) for c in range(total)]
    table = pa.concat_tables(parts)
    metadata = {
        "pinhop_version": __version__,
        "schema_version": SCHEMA_VERSION,
        "sweep": settings,
        "limits": limits.as_dict(),
        "constraints": list(CONSTRAINTS),
        "rows": table.num_rows,
    }
    table = table.replace_schema_metadata({b"pinhop": json.dumps(metadata).encode()})
    write_parquet(out, table)
    shutil.rmtree(folder)
    feasible = int(np.count_nonzero(table.column("feasible").to_numpy()))
    return SweepReport(out, table.num_rows, computed, reused, seconds, feasible, cpu)
