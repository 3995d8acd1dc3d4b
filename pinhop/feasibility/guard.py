"""The planner refuses infeasible hops: a typed error that says what, by how much, where.

``pinhop plan`` and :class:`~pinhop.control.hopping.HoppingController` call
:func:`require_feasible` on every requested hop (unless told ``--allow-infeasible`` /
``ControllerSettings.allow_infeasible``). It evaluates the hop as
:func:`pinhop.feasibility.evaluation.evaluate` does -- the stance before it from the
previous hop's objectives (steady state for a first hop or a lone ``pinhop plan``), the
flight, the touch-down impact -- and raises :class:`ConstraintViolationError` naming the
first constraint violated along the hop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from pinhop.errors import InfeasibleHopError
from pinhop.feasibility.constraints import FeasibilityLimits
from pinhop.feasibility.evaluation import STATUS_FAILED, Evaluation, evaluator_for
from pinhop.model.robot import Robot
from pinhop.planning.sequence import HopSpec

#: A shape selector: (hop number, requested spec, previous flown spec) -> the spec to fly.
SelectShapes = Callable[[int, HopSpec, HopSpec | None], HopSpec]


class ConstraintViolationError(InfeasibleHopError):
    """A requested hop violates one of the robot's limits (or cannot be planned at all).

    Attributes:
        constraint: The binding constraint (see :mod:`pinhop.feasibility.constraints`), or
            "planning".
        margin: Its normalised margin (negative).
        phase: "stance" (before the flight), "flight" or "impact".
        time: Hop time of the first violation [s] (-T_st..0 stance, 0..T_fl flight).
        hop_index: The hop's number in a sequence (None for a single hop).
        evaluation: The full evaluation (every margin, the plan's key figures).
    """

    def __init__(self, evaluation: Evaluation, hop_index: int | None = None) -> None:
        b = evaluation.binding
        self.constraint = b.constraint
        self.margin = b.margin
        self.phase = b.phase
        self.time = b.time
        self.hop_index = hop_index
        self.evaluation = evaluation
        which = "the hop" if hop_index is None else f"hop {hop_index}"
        if evaluation.status == STATUS_FAILED:
            text = f"{which} cannot be planned ({b.constraint}): {evaluation.cause}"
        else:
            when = f"{b.time:+.4f} s" if math.isfinite(b.time) else "?"
            others = [k for k in evaluation.violations if k != b.constraint]
            also = f" (also violated: {', '.join(others)})" if others else ""
            text = (
                f"{which} violates {b.constraint} by {-b.margin:.3g} of its scale (normalised "
                f"margin {b.margin:.3g}) in the {b.phase} at hop time t = {when}{also}"
            )
        super().__init__(
            f"{text}; allow_infeasible / --allow-infeasible plans it anyway"
        )


_CACHE: dict[tuple, Evaluation] = {}


def check_hop(
    robot: Robot,
    spec: HopSpec,
    previous: HopSpec | None = None,
    limits: FeasibilityLimits | None = None,
) -> Evaluation:
    """Evaluate a requested hop (cached per robot, spec, previous spec and limits)."""
    key = (id(robot), spec, None if previous is None else previous.objective, limits)
    found = _CACHE.get(key)
    if found is None:
        if len(_CACHE) > 4096:
            _CACHE.clear()
        found = _CACHE[key] = evaluator_for(robot, limits).evaluate(spec, previous)
    return found


def require_feasible(
    robot: Robot,
    spec: HopSpec,
    previous: HopSpec | None = None,
    limits: FeasibilityLimits | None = None,
    hop_index: int | None = None,
) -> Evaluation:
    """The evaluation of a feasible hop; raise if it is not.

    Raises:
        ConstraintViolationError: The hop violates a limit or cannot be planned.
    """
    evaluation = check_hop(robot, spec, previous, limits)
    if not evaluation.feasible:
        raise ConstraintViolationError(evaluation, hop_index)
    return evaluation


def guarded_source(
    robot: Robot,
    source: Callable[[int], HopSpec | None],
    selector: SelectShapes | None = None,
    check: bool = True,
    count: int | None = None,
    limits: FeasibilityLimits | None = None,
) -> Callable[[int], HopSpec | None]:
    """Wrap a controller's hop source: choose each hop's shapes, refuse infeasible hops.

    Args:
        robot: The robot.
        source: ``k -> HopSpec | None`` as the controller takes it.
        selector: Optional shape selector (e.g. :class:`~pinhop.feasibility.query.ShapeSelector`).
        check: Refuse infeasible hops (raise :class:`ConstraintViolationError`).
        count: The number of hops when known (a list): they are all resolved and checked
            at once, so a bad hop fails before the run starts.
        limits: The limits (default the robot's).

    Returns:
        The wrapped source; hop k is resolved once and the same spec returned afterwards.
    """
    if selector is None and not check:
        return source
    flown: dict[int, HopSpec | None] = {}

    def resolved(k: int) -> HopSpec | None:
        if k in flown:
            return flown[k]
        spec = source(k)
        if spec is not None:
            previous = resolved(k - 1) if k > 0 else None
            if selector is not None:
                spec = selector(k, spec, previous)
            if check:
                require_feasible(robot, spec, previous, limits, hop_index=k)
        flown[k] = spec
        return spec

    if count is not None:
        for k in range(count):
            resolved(k)
    return resolved


def request_spec(request: dict[str, Any]) -> HopSpec:
    """The :class:`HopSpec` of a ``plan_flight`` keyword request (``pinhop plan``)."""
    return HopSpec(
        request["objective"], request["takeoff"], request["touchdown"],
        request.get("foot_motion"), request.get("clearance"),
    )
