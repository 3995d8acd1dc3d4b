"""Stop conditions: when a run ends before its duration, and how often a backend must ask.

A stop condition is called as ``condition(observation, events)`` with the current
:class:`~pinhop.control.interface.Observation` and the contact events so far; it answers
True (stop now, the run ends normally), False or None (go on), or a time [s] (end the run
then: exact whatever the polling). How often it is asked is part of its type
(:class:`Polling`):

* ``EVERY_STEP``: after every logged step (a plain callable is treated so). The backend then
  returns to Python at every step, which costs most of the compiled step's speed.
* ``AT_EVENTS``: where the controller is called: the start, each touch-down and take-off,
  each schedule expiry, and each control instant of a held command. A condition on the
  events (N touch-downs) or on a time it can answer in advance is exact so.
* ``AT_CHUNKS``: at least at every log chunk boundary (``LogRecorder.chunk_rows`` steps)
  and at the events: for conditions set from outside the run, e.g. by a signal handler.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from pinhop.errors import ConfigurationError


class Polling(enum.Enum):
    """How often a backend must ask a stop condition."""

    EVERY_STEP = "every-step"
    AT_EVENTS = "at-events"
    AT_CHUNKS = "at-chunks"


#: What a stop condition may answer: stop now (True), go on (False, None), or an end time.
Verdict = bool | float | None


class StopCondition:
    """A stop condition with its polling (see the module doc).

    Args:
        condition: ``condition(observation, events) -> bool | float | None``.
        polling: How often it must be asked.
    """

    __slots__ = ("condition", "polling")

    def __init__(
        self,
        condition: Callable[[Any, Sequence[Any]], Verdict],
        polling: Polling = Polling.EVERY_STEP,
    ) -> None:
        if not callable(condition):
            raise ConfigurationError(f"a stop condition must be callable, got {condition!r}")
        if not isinstance(polling, Polling):
            raise ConfigurationError(f"StopCondition polling must be a Polling, got {polling!r}")
        self.condition = condition
        self.polling = polling

    def __call__(self, observation: Any, events: Sequence[Any]) -> Verdict:
        """The condition's answer for ``observation`` and the ``events`` so far."""
        return self.condition(observation, events)

    def __repr__(self) -> str:
        return f"StopCondition({self.condition!r}, {self.polling})"


def as_stop_condition(stop: object) -> StopCondition | None:
    """``stop`` as a :class:`StopCondition` (a plain callable polls at every step).

    Raises:
        ConfigurationError: ``stop`` is neither None nor callable.
    """
    if stop is None or isinstance(stop, StopCondition):
        return stop
    if not callable(stop):
        raise ConfigurationError(f"a stop condition must be callable, got {stop!r}")
    return StopCondition(stop, Polling.EVERY_STEP)


def at_events(condition: Callable[[Any, Sequence[Any]], Verdict]) -> StopCondition:
    """Decorator: ``condition`` polled where the controller is called (:data:`AT_EVENTS`)."""
    return StopCondition(condition, Polling.AT_EVENTS)


def at_chunks(condition: Callable[[Any, Sequence[Any]], Verdict]) -> StopCondition:
    """Decorator: ``condition`` polled at chunk boundaries and events (:data:`AT_CHUNKS`)."""
    return StopCondition(condition, Polling.AT_CHUNKS)


#: The name the simulator's stop conditions had before :class:`StopCondition` (kept).
event_driven = at_events


def verdict(answer: object, t_end: float) -> tuple[bool, float]:
    """``(stop now, end time)`` from a stop condition's answer (bool, None or a time).

    Raises:
        ConfigurationError: The answer is neither a bool, None nor a number, or is NaN.
    """
    if answer is None or isinstance(answer, bool | np.bool_):
        return bool(answer), t_end
    try:
        when = float(answer)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(
            f"a stop condition must return a bool or a time [s], got {answer!r}"
        ) from exc
    if math.isnan(when):
        raise ConfigurationError("a stop condition returned NaN as its end time")
    return False, min(t_end, when)
