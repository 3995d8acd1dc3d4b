"""External forces on the simulated robot: pushes at chosen times or phases of a hop.

A :class:`Push` is a constant force (world axes) on one body of the robot, applied at a
point of that body (its COM by default) over a window ``[start, start + duration)``. It is
given either as an impulse [N s] (the force is ``impulse / duration``) or as a force [N].
The window starts

* at a chosen time (``time``), or
* at a chosen phase of a hop (``phase = "flight"`` or ``"stance"``, ``hop = k``, ``fraction
  = f``): ``f`` of the way through flight k (from its take-off; flight 0 starts with the
  run) or through the stance after flight k (from its touch-down). A phase's duration is
  not known until it ends, so the instant is placed with the same phase's measured
  duration in the previous hop (``hop >= 1``), as an experimenter who times a push from
  the hops before would. A phase that ends before the instant gets no push.

Both the compiled backend and the oracle of the tests apply the pushes the same way
(:class:`PushTimeline` is shared): a step ends on every window's start and end, the force
enters the dynamics as the generalized force ``J_p^T F`` of the point's Jacobian (explicit
over the step, like the feed-forward torque). In flight the projection onto the exact COG
parabola and mu_G goes on with the push's share: each pushed step restarts the invariants
from its start state with the COG acceleration ``g + F / m`` and the rate of mu_G
``(p - c) x F`` (p the point, c the COG, both at the step's start), and the step after the
push restarts them without it; so an impulse changes the COG momentum by exactly itself.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pinhop.errors import ConfigurationError, SimulationError

#: The pushable bodies: name -> Pinocchio joint index of the body (planar root = lower leg).
BODIES = {"lower_leg": 1, "upper_leg": 2, "body": 3}
#: Phases a push can be timed in.
PHASES = ("flight", "stance")
#: Default duration of an impulse [s].
DEFAULT_PUSH_DURATION = 0.01


def _finite_pair(owner: str, name: str, value: object) -> tuple[float, float]:
    try:
        x, y = (float(c) for c in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{owner}.{name} must be two numbers (x, y), got {value!r}") \
            from exc
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ConfigurationError(f"{owner}.{name} must be finite, got {value!r}")
    return x, y


@dataclass(frozen=True)
class Push:
    """A constant external force on one body over a time window.

    Attributes:
        impulse: Impulse (x, y) in world axes [N s]; the force is ``impulse / duration``.
            Give either this or ``force``.
        force: Force (x, y) in world axes [N].
        duration: Length of the window [s], in (0, 1].
        body: ``"body"``, ``"upper_leg"`` or ``"lower_leg"``.
        point: Point of application in the body's joint frame [m]; None: the body's COM.
        time: Start of the window [s] (a time push), or None for a phase push.
        phase: ``"flight"`` or ``"stance"`` (a phase push).
        hop: Hop index k of the phase, >= 1.
        fraction: Where in the phase the window starts, in [0, 1).
    """

    impulse: tuple[float, float] | None = None
    force: tuple[float, float] | None = None
    duration: float = DEFAULT_PUSH_DURATION
    body: str = "body"
    point: tuple[float, float] | None = None
    time: float | None = None
    phase: str | None = None
    hop: int | None = None
    fraction: float | None = None

    def __post_init__(self) -> None:
        """Validate: one of impulse/force, one of time/phase, finite numbers."""
        if (self.impulse is None) == (self.force is None):
            raise ConfigurationError("Push needs exactly one of impulse [N s] or force [N]")
        for name in ("impulse", "force", "point"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _finite_pair("Push", name, value))
        if not (isinstance(self.duration, int | float) and math.isfinite(self.duration)
                and 0.0 < self.duration <= 1.0):
            raise ConfigurationError(f"Push.duration must be in (0, 1] s, got {self.duration!r}")
        if self.body not in BODIES:
            raise ConfigurationError(
                f"Push.body must be one of {sorted(BODIES)}, got {self.body!r}"
            )
        if self.time is not None:
            if self.phase is not None or self.hop is not None or self.fraction is not None:
                raise ConfigurationError("Push: give either time or phase/hop/fraction, not both")
            if not (isinstance(self.time, int | float) and math.isfinite(self.time)):
                raise ConfigurationError(f"Push.time must be a finite time [s], got {self.time!r}")
            return
        if self.phase not in PHASES:
            raise ConfigurationError(
                f"Push.phase must be one of {PHASES} (or give a time), got {self.phase!r}"
            )
        if not (isinstance(self.hop, int) and not isinstance(self.hop, bool) and self.hop >= 1):
            raise ConfigurationError(f"Push.hop must be an integer >= 1, got {self.hop!r}")
        if not (isinstance(self.fraction, int | float) and math.isfinite(self.fraction)
                and 0.0 <= self.fraction < 1.0):
            raise ConfigurationError(f"Push.fraction must be in [0, 1), got {self.fraction!r}")

    @property
    def force_vector(self) -> tuple[float, float]:
        """The force applied over the window [N]."""
        if self.force is not None:
            return self.force
        assert self.impulse is not None
        return (self.impulse[0] / self.duration, self.impulse[1] / self.duration)

    def resolved_point(self, model: pin.Model) -> tuple[float, float]:
        """The point of application in the body's joint frame [m] (default: its COM)."""
        if self.point is not None:
            return self.point
        lever = model.inertias[BODIES[self.body]].lever
        return (float(lever[0]), float(lever[1]))


def pushes_tuple(pushes: Sequence[Push] | None) -> tuple[Push, ...]:
    """Validated pushes as a tuple (raises :class:`ConfigurationError` for foreign items)."""
    if pushes is None:
        return ()
    out = tuple(pushes)
    for k, push in enumerate(out):
        if not isinstance(push, Push):
            raise ConfigurationError(f"pushes[{k}] must be a Push, got {type(push).__name__}")
    return out


@dataclass(frozen=True)
class ActivePush:
    """The external force acting over one step: joint index, point, force (or none)."""

    joint: int
    point: tuple[float, float]
    force: tuple[float, float]


NO_PUSH = ActivePush(0, (0.0, 0.0), (0.0, 0.0))


class PushTimeline:
    """When each push acts in one run (the backends step on its instants).

    Args:
        pushes: The pushes.
        model: The simulated robot's model (for the default points).
        t0: Start of the run [s]; the run starts in flight 0 when ``in_flight``.
        in_flight: Whether the run starts in flight.
    """

    def __init__(self, pushes: Sequence[Push], model: pin.Model, t0: float,
                 in_flight: bool) -> None:
        self._model = model
        self._windows: list[tuple[float, float, Push]] = []
        self._pending = [p for p in pushes if p.time is None]
        for push in pushes:
            if push.time is not None:
                self._windows.append((push.time, push.time + push.duration, push))
        # phase starts: flight k starts at take-off k (flight 0 at the run's start)
        self._flight_starts: list[float] = [t0] if in_flight else []
        self._stance_starts: list[float] = []

    @property
    def empty(self) -> bool:
        """True when no push can act in this run."""
        return not self._windows and not self._pending

    @property
    def windows(self) -> tuple[tuple[float, float, Push], ...]:
        """The windows resolved so far: (start, end, push)."""
        return tuple(self._windows)

    def on_event(self, kind: str, time: float) -> None:
        """A touch-down (``"touchdown"``) or take-off (``"takeoff"``) at ``time``."""
        if kind == "takeoff":
            self._flight_starts.append(time)
            self._resolve("flight", self._flight_starts, self._stance_starts)
        elif kind == "touchdown":
            self._stance_starts.append(time)
            self._resolve("stance", self._stance_starts, self._flight_starts)

    def _resolve(self, phase: str, starts: list[float], others: list[float]) -> None:
        # phase index k started at starts[k]; the same phase of hop k - 1 lasted from
        # starts[k - 1] to the other phase's start that followed it
        k = len(starts) - 1
        if k < 1:
            return
        begin = starts[k - 1]
        ends = [t for t in others if t > begin]
        if not ends:
            return
        previous = ends[0] - begin
        keep = []
        for push in self._pending:
            if push.phase == phase and push.hop == k:
                assert push.fraction is not None
                start = starts[k] + push.fraction * previous
                self._windows.append((start, start + push.duration, push))
            else:
                keep.append(push)
        self._pending = keep

    def next_instant(self, time: float, tolerance: float) -> float:
        """The first window start or end after ``time`` (inf: none)."""
        best = math.inf
        for start, end, _ in self._windows:
            for instant in (start, end):
                if instant > time + tolerance and instant < best:
                    best = instant
        return best

    def active(self, time: float, tolerance: float) -> ActivePush:
        """The force acting over the step that starts at ``time``.

        Raises:
            SimulationError: Two pushes on different bodies or points overlap.
        """
        acting = [p for start, end, p in self._windows
                  if start - tolerance <= time < end - tolerance]
        if not acting:
            return NO_PUSH
        first = acting[0]
        joint, point = BODIES[first.body], first.resolved_point(self._model)
        fx = fy = 0.0
        for push in acting:
            if BODIES[push.body] != joint or push.resolved_point(self._model) != point:
                raise SimulationError(
                    f"pushes on different bodies or points overlap at t = {time:.6f} s"
                )
            f = push.force_vector
            fx, fy = fx + f[0], fy + f[1]
        return ActivePush(joint, point, (fx, fy))


def generalized_force(model: pin.Model, data: pin.Data, q: np.ndarray, push: ActivePush
                      ) -> tuple[np.ndarray, tuple[float, float]]:
    """``J_p^T F`` of a push at configuration ``q`` (nv,) and the point in the world [m].

    Pinocchio in Python: the oracle's version of ``push_generalized`` in ``src/push.h``
    (the same operations).
    """
    if push.joint == 0:
        return np.zeros(model.nv), (0.0, 0.0)
    pin.computeJointJacobians(model, data, q)
    jac = pin.getJointJacobian(model, data, push.joint, pin.LOCAL_WORLD_ALIGNED)
    rot = data.oMi[push.joint].rotation
    px, py = push.point
    rx = rot[0, 0] * px + rot[0, 1] * py
    ry = rot[1, 0] * px + rot[1, 1] * py
    fx, fy = push.force
    moment = rx * fy - ry * fx
    origin = data.oMi[push.joint].translation
    world = (float(origin[0] + rx), float(origin[1] + ry))
    gen = np.array([jac[0, i] * fx + jac[1, i] * fy + jac[5, i] * moment
                    for i in range(model.nv)])
    return gen, world
