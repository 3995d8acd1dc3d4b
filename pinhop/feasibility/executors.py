"""Sweep executors: where the chunks run (this process, a local process pool, a Dask cluster).

A chunk is the unit of work of every executor: :func:`run_chunk` evaluates one in a worker
(one :class:`~pinhop.feasibility.evaluator.Evaluator` per worker thread, built at its first
chunk and reused). Each executor's ``run`` yields ``(chunk, columns)`` as chunks finish;
what a chunk holds does not depend on which executor ran it.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from pinhop.errors import ConfigurationError
from pinhop.feasibility.constraints import FeasibilityLimits
from pinhop.feasibility.evaluator import Evaluator
from pinhop.feasibility.sweep_spec import SweepSpec
from pinhop.model.robot import load_robot

#: A chunk task: (settings, chunk) -> the chunk's columns.
Task = Callable[[dict, int], dict]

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


def _serial(
    settings: dict, chunks: list[int], task: Task = run_chunk
) -> Iterable[tuple[int, dict]]:
    """Evaluate the chunks one after the other in this process."""
    for c in chunks:
        yield c, task(settings, c)


class _ProcessPool:
    """A local pool of ``workers`` processes, one BLAS thread each, deaf to Ctrl-C."""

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

    def run(
        self, settings: dict, chunks: list[int], task: Task = run_chunk
    ) -> Iterable[tuple[int, dict]]:
        """Submit every chunk; yield them as they finish."""
        futures = {self.pool.submit(task, settings, c): c for c in chunks}
        for fut in self._cf.as_completed(futures):
            yield futures[fut], fut.result()

    def close(self) -> None:
        """Stop the workers, dropping the chunks not started."""
        self.pool.shutdown(wait=True, cancel_futures=True)


class _Dask:
    """A Dask cluster: a scheduler address (a client of our own) or a given client."""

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

    def run(
        self, settings: dict, chunks: list[int], task: Task = run_chunk
    ) -> Iterable[tuple[int, dict]]:
        """Submit every chunk; yield them as they finish."""
        # pure=False: a chunk is a task of its own even if an identical one ran before
        self.futures = [self.client.submit(task, settings, c, pure=False) for c in chunks]
        index = {f.key: c for f, c in zip(self.futures, chunks, strict=True)}
        for fut in self._distributed.as_completed(self.futures):
            yield index[fut.key], fut.result()

    def close(self) -> None:
        """Cancel what is left; close the client if it is ours."""
        if self.futures:
            self.client.cancel(self.futures)
        if self._own:
            self.client.close()


__all__ = ["CPU_KEY", "run_chunk"]
