"""The paper's two experiments (section 4), run closed loop on the compliant ground.

* :func:`steady_state_config` -- section 4.1: nu = 1 m/s, lambda = 0.4 m, delta = 0, the paper's
  take-off and touch-down shapes, hop after hop;
* :func:`transition_config` -- section 4.2: a first hop as in 4.1, the next with step length and
  velocity +20 % in one hop, then steady at the new values.

:func:`run_experiment` executes an :class:`ExperimentConfig` with the
:class:`~pinhop.control.hopping.HoppingController` in pinhop's
:class:`~pinhop.sim.simulator.Simulator` and measures every hop (:class:`HopMetrics`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from pinhop.control.hopping import HoppingController, HopRecord
from pinhop.errors import ConfigurationError
from pinhop.experiments.config import (  # noqa: F401 - re-exported
    MAX_HOPS,
    PAPER_HOP,
    ExperimentConfig,
    steady_state,
    steady_state_config,
    transition,
    transition_config,
)
from pinhop.experiments.metrics import (  # noqa: F401 - re-exported
    _HOP_FIELDS,
    IMPACT_WINDOW,
    LOADED_FRACTION,
    HopMetrics,
    HopTable,
    _meter,
    hop_metrics,
    measure_hops,
)
from pinhop.experiments.overlays import (  # noqa: F401 - re-exported
    _empty_overlays,
    _fill_overlays,
    _RecordIndex,
    planned_arrays,
)
from pinhop.experiments.result import (  # noqa: F401 - re-exported
    ExperimentResult,
    _json_number,
    _last_time,
    _row_keys,
    _tail_arrays,
)
from pinhop.experiments.stream_sink import (  # noqa: F401 - re-exported
    CompactRecord,
    PlanSummary,
    StanceSummary,
    _compact,
    _span_end,
    _Stream,
)
from pinhop.experiments.streaming import (  # noqa: F401 - re-exported
    HopMeter,
    S,
    StreamingNpzWriter,
)
from pinhop.experiments.streaming import body_angles as body_angles
from pinhop.model.robot import Robot, load_robot
from pinhop.sim.log import LogRecorder
from pinhop.sim.simulator import (
    DEFAULT_DT_FLIGHT,
    DEFAULT_DT_STANCE,
    SimulationResult,
    Simulator,
)
from pinhop.sim.stop import Polling, StopCondition

#: In-memory rows of a streamed run (:func:`run_experiment` with ``log_path``) at most:
#: the figures and playback see every k-th step, k = ceil(estimated steps / this).
DEFAULT_MEMORY_ROWS = 200_000

#: Steps per simulated second used to choose that k (section 4.1 takes ~3000 at the
#: default steps; the estimate scales with 1/dt).
_STEPS_PER_SECOND_AT_DEFAULTS = 3000.0


def run_experiment(
    config: ExperimentConfig,
    robot: Robot | None = None,
    progress: bool | None = None,
    backend: str = "auto",
    *,
    interrupt: Callable[[], str | None] | None = None,
    log_path: str | Path | None = None,
    memory_rows: int = DEFAULT_MEMORY_ROWS,
    chunk_rows: int = 65536,
    log_every: int = 1,
) -> ExperimentResult:
    """Run ``config`` closed loop and measure every hop.

    The robot starts at the first planned take-off (as the paper sets its first hop
    manually); the run ends shortly after the last flight's touch-down, or at a failure
    (the log is kept up to it and ``result.simulation.failure`` says when and why), or when
    ``interrupt`` answers.

    Args:
        config: The experiment.
        robot: The robot; default :func:`load_robot`.
        progress: Show a progress bar (None: automatic).
        backend: Simulation backend, ``"auto"``, ``"native"`` or ``"python"``
            (:class:`~pinhop.sim.simulator.Simulator`).
        interrupt: Polled with the run's stop condition (``Polling.AT_CHUNKS``: at each
            contact event and controller call, and at least every ``chunk_rows`` steps); a
            non-empty answer (the reason, e.g. "SIGINT") stops the run there, with
            ``result.stopped`` set to it.
        log_path: Stream the log to this ``.npz`` file in chunks of ``chunk_rows`` rows
            (memory bounded for any run length); :meth:`ExperimentResult.write_log` then
            writes the file (every row) and ``result.log`` holds every k-th row only,
            k = ceil(estimated steps / ``memory_rows``) (``log.meta["decimation"]``).
        memory_rows: With ``log_path``: most rows kept in memory (0: none).
        chunk_rows: With ``log_path``: rows per chunk.
        log_every: With ``log_path``: write every ``log_every``-th step to the file (1:
            every step; the hops are measured on every step regardless).

    Returns:
        The result with its per-hop metrics.
    """
    _check_run_arguments(interrupt, memory_rows, log_every)
    robot = robot if robot is not None else load_robot()
    controller = HoppingController(robot, list(config.hops), config.controller)
    q0, v0 = controller.initial_state()
    sim = Simulator(
        robot,
        ground=config.ground,
        terrain=config.terrain,
        dt_flight=config.dt_flight,
        dt_stance=config.dt_stance,
        progress=progress,
        backend=backend,
    )
    estimate = sum(h.objective.step_length / h.objective.velocity for h in config.hops)
    duration = 3.0 * estimate + 1.0
    stopped: list[str] = []
    stop = _stop_condition(controller, interrupt, stopped)
    writer = stream = recorder = None
    if log_path is not None:
        writer = StreamingNpzWriter(log_path)
        stream, recorder = _streamed_recording(
            writer, config, robot, controller, estimate, memory_rows, chunk_rows, log_every
        )
    try:
        result = sim.run(controller, q0, v0, duration, stop=stop, recorder=recorder)
        if stream is not None:
            stream.finish()
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    records = tuple(controller.records)
    result, hops, kept = _measure(result, stream, robot, records, config.friction)
    result, after_end = _judge_the_end(result, controller, records)
    return ExperimentResult(
        config=config, robot=robot, simulation=result, records=records, hops=hops,
        stopped=stopped[0] if stopped else None, log_writer=writer, after_end=after_end,
        kept_arrays=kept,
    )


def _check_run_arguments(
    interrupt: Callable[[], str | None] | None, memory_rows: int, log_every: int
) -> None:
    """Reject a non-callable ``interrupt`` and bad ``memory_rows`` or ``log_every``."""
    if interrupt is not None and not callable(interrupt):
        raise ConfigurationError(f"interrupt must be callable, got {type(interrupt).__name__}")
    if isinstance(memory_rows, bool) or not isinstance(memory_rows, int) or memory_rows < 0:
        raise ConfigurationError(f"memory_rows must be an integer >= 0, got {memory_rows!r}")
    if isinstance(log_every, bool) or not isinstance(log_every, int) or log_every < 1:
        raise ConfigurationError(f"log_every must be an integer >= 1, got {log_every!r}")


#: Stance logged after the last touch-down, for its footfall [s].
_SETTLE = 0.02


def _stop_condition(
    controller: HoppingController,
    interrupt: Callable[[], str | None] | None,
    stopped: list[str],
) -> StopCondition:
    """The run's stop: ``interrupt``'s answer (appended to ``stopped``), or the end time.

    Polled at the events and at least at every log chunk (pinhop.sim.stop): the end time is
    exact, and a signal's interrupt is seen within a chunk of steps.
    """

    def condition(observation: object, events: object) -> float | bool:
        if interrupt is not None:
            reason = interrupt()
            if reason:
                stopped.append(str(reason))
                return True
        # once the last flight has landed: end the run ``_SETTLE`` after its touch-down
        record = controller.records[-1] if controller.records else None
        if controller.done and record is not None and record.touchdown_time is not None:
            return record.touchdown_time + _SETTLE
        return False

    return StopCondition(condition, Polling.AT_CHUNKS)


def _streamed_recording(
    writer: StreamingNpzWriter,
    config: ExperimentConfig,
    robot: Robot,
    controller: HoppingController,
    estimate: float,
    memory_rows: int,
    chunk_rows: int,
    log_every: int,
) -> tuple[_Stream, LogRecorder]:
    """The sink and recorder of a run whose log streams to ``writer``.

    The sink keeps every k-th row in memory, k = ceil(estimated steps / ``memory_rows``).
    """
    steps = estimate * _STEPS_PER_SECOND_AT_DEFAULTS * (
        DEFAULT_DT_FLIGHT + DEFAULT_DT_STANCE
    ) / (config.dt_flight + config.dt_stance)
    every = max(1, math.ceil(steps / memory_rows)) if memory_rows else 0
    stream = _Stream(writer, controller, every, log_every)
    recorder = LogRecorder(sink=stream, chunk_rows=chunk_rows)
    recorder.begin(robot.params)  # the backend does it too; the sink needs it first
    stream.meter = _meter(robot, recorder.events)
    return stream, recorder


def _measure(
    result: SimulationResult,
    stream: _Stream | None,
    robot: Robot,
    records: tuple[HopRecord, ...],
    friction: float,
) -> tuple[SimulationResult, HopTable, dict[str, np.ndarray] | None]:
    """The hops' metrics; for a streamed run also its in-memory log and their overlays."""
    if stream is None:
        return result, measure_hops(robot, result.log, records, friction), None
    result, kept = stream.log(result)
    return result, hop_metrics(robot, stream.meter, records, friction), kept


#: Failure kinds that the hold after the last touch-down does not turn into a failed run:
#: the contact criteria, which the hops' own steps are judged by up to their touch-down.
_END_EXEMPT = ("slipped", "tipped")


def _judge_the_end(
    result: SimulationResult, controller: HoppingController, records: tuple[HopRecord, ...]
) -> tuple[SimulationResult, str | None]:
    """Judge the end of a run by the criteria of its hops (a hop ends at its touch-down).

    Once the last flight has landed, the run only holds the robot for a moment to log the
    footfall; no stance was planned there. A slip or tip in that hold is reported
    (``after_end``) but is not the run's failure, as it would not be one of any earlier hop.
    """
    failure = result.failure
    last = records[-1] if records else None
    if (
        failure is None
        or not controller.done
        or last is None
        or last.touchdown_time is None
        or failure.time < last.touchdown_time
        or failure.kind not in _END_EXEMPT
    ):
        return result, None
    log = dataclasses.replace(
        result.log, failure=None, meta={**result.log.meta, "after_last_touchdown": str(failure)}
    )
    return dataclasses.replace(result, log=log, failure=None), str(failure)
