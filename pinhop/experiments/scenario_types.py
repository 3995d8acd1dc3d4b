"""The robustness scenario types: :class:`Scenario`, :class:`TerrainSurprise`, results."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pinhop.control.hopping import ControllerSettings
from pinhop.errors import ConfigurationError
from pinhop.experiments.config import ExperimentConfig, steady_state_config
from pinhop.experiments.result import ExperimentResult
from pinhop.sim.disturbance import Push, pushes_tuple
from pinhop.sim.ground import GroundParameters
from pinhop.sim.mismatch import RobotMismatch
from pinhop.sim.sensors import SensorModel

#: A step within this of the objective counts as recovered [m] (issue 13's 5 mm).
RECOVERY_TOLERANCE = 5e-3
#: Issue 13's acceptance: back within ``RECOVERY_TOLERANCE`` within this many hops.
RECOVERY_HOPS = 3
#: The mean step error is taken over at most this many last hops.
MEAN_WINDOW = 100


@dataclass(frozen=True)
class TerrainSurprise:
    """A ground that steps by ``±height`` every ``every`` hops, unknown to the controller.

    Each riser is placed during the run, at the touch-down before the hop that meets it:
    half a nominal step (``step_length / 2``) ahead of the foothold the foot found, so the
    foot flies over it wherever the footholds drifted to (risers placed in advance end up
    under a foot after a few tens of hops of millimetre errors). Each step goes up or down
    at random (seeded), the level staying within ``±max_level``. The simulator evaluates
    this terrain through callbacks (:class:`SurpriseSteps`); it only ever changes ahead of
    the foot.

    Attributes:
        height: Size of each step [m].
        every: Hops between steps.
        first: Hop whose landing is the first on a new level.
        step_length: Nominal step length [m] that places the risers.
        max_level: Largest height of a level above or below 0 [m].
        seed: Seed of the up/down choices.
    """

    height: float = 0.02
    every: int = 3
    first: int = 5
    step_length: float = 0.4
    max_level: float = 0.06
    seed: int = 0

    def __post_init__(self) -> None:
        """Validate."""
        for name in ("height", "step_length", "max_level"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ConfigurationError(f"TerrainSurprise.{name} must be positive, "
                                         f"got {value!r}")
        for name in ("every", "first"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ConfigurationError(f"TerrainSurprise.{name} must be an integer >= 1, "
                                         f"got {value!r}")

    def hops(self, count: int) -> list[int]:
        """The hops (landings) that meet a new level, up to ``count`` hops."""
        return list(range(self.first, count, self.every))

    def terrain(self) -> SurpriseSteps:
        """A fresh terrain for one run (flat until the first riser is placed)."""
        return SurpriseSteps(self)


class SurpriseSteps:
    """The terrain of a :class:`TerrainSurprise`, its risers placed as the run goes.

    Args:
        surprise: The surprise it follows.
    """

    def __init__(self, surprise: TerrainSurprise) -> None:
        self.surprise = surprise
        self._rng = np.random.default_rng(surprise.seed)
        self.edges: list[float] = []
        self.levels: list[float] = [0.0]

    def height(self, x: float) -> float:
        """The level at ``x`` [m] (a riser's right-hand level at its edge)."""
        level = self.levels[0]
        for edge, after in zip(self.edges, self.levels[1:], strict=True):
            if x < edge:
                break
            level = after
        return level

    def slope(self, x: float) -> float:
        """Zero: flat levels."""
        return 0.0

    def touchdown(self, hop: int, foot_x: float) -> None:
        """Hop ``hop`` landed at ``foot_x``: place the riser of hop ``hop + 1`` if it has one."""
        s = self.surprise
        if hop + 1 < s.first or (hop + 1 - s.first) % s.every:
            return
        edge = foot_x + 0.5 * s.step_length
        if self.edges and edge <= self.edges[-1]:
            return
        level = self.levels[-1]
        sign = 1.0 if self._rng.random() < 0.5 else -1.0
        if abs(level + sign * s.height) > s.max_level + 1e-12:
            sign = -sign
        self.edges.append(edge)
        self.levels.append(level + sign * s.height)

    def __repr__(self) -> str:
        """The surprise and the risers so far."""
        return f"SurpriseSteps({self.surprise!r}, edges={self.edges}, levels={self.levels})"


@dataclass(frozen=True)
class Scenario:
    """A closed-loop run with what the controller does not know.

    Attributes:
        name: Short name.
        experiment: The hops, controller settings and ground.
        pushes: External forces.
        sensors: Observation model; None: the exact state.
        mismatch: The simulated robot's differences from the controller's model.
        surprise: A stepping ground the controller believes flat; None: the experiment's
            terrain.
    """

    name: str
    experiment: ExperimentConfig
    pushes: tuple[Push, ...] = ()
    sensors: SensorModel | None = None
    mismatch: RobotMismatch = field(default_factory=RobotMismatch)
    surprise: TerrainSurprise | None = None

    def __post_init__(self) -> None:
        """Validate the types."""
        if not isinstance(self.experiment, ExperimentConfig):
            raise ConfigurationError("Scenario.experiment must be an ExperimentConfig")
        object.__setattr__(self, "pushes", pushes_tuple(self.pushes))
        if self.sensors is not None and not isinstance(self.sensors, SensorModel):
            raise ConfigurationError("Scenario.sensors must be a SensorModel or None")
        if not isinstance(self.mismatch, RobotMismatch):
            raise ConfigurationError("Scenario.mismatch must be a RobotMismatch")
        if self.surprise is not None and not isinstance(self.surprise, TerrainSurprise):
            raise ConfigurationError("Scenario.surprise must be a TerrainSurprise or None")

    @classmethod
    def steady(cls, name: str, hops: int = 200, controller: ControllerSettings | None = None,
               ground: GroundParameters | None = None, **kwargs: Any) -> Scenario:
        """Section 4.1 with ``hops`` hops and the given unknowns."""
        options: dict[str, Any] = {}
        if controller is not None:
            options["controller"] = controller
        if ground is not None:
            options["ground"] = ground
            options["friction"] = ground.friction
        return cls(name=name, experiment=steady_state_config(hops, **options), **kwargs)

    def disturbed_hops(self) -> list[int]:
        """Hops whose step a disturbance hits first (for the recovery count)."""
        hops = []
        for push in self.pushes:
            if push.hop is not None:
                hops.append(push.hop if push.phase == "flight" else push.hop + 1)
        if self.surprise is not None:
            hops.extend(self.surprise.hops(len(self.experiment.hops)))
        return sorted(set(hops))


@dataclass(frozen=True)
class ScenarioResult:
    """A scenario's run and its step measures (SI units).

    Attributes:
        scenario: What was run.
        experiment: The run (log, controller records, per-hop metrics).
        step_errors: |step length - objective| per completed hop [m].
        disturbed: The hops a disturbance hit first (time pushes are placed by their time).
    """

    scenario: Scenario
    experiment: ExperimentResult
    step_errors: np.ndarray
    disturbed: tuple[int, ...]

    @property
    def completed(self) -> bool:
        """True when every hop was completed without a failure."""
        return self.experiment.ok

    @property
    def mean_error(self) -> float:
        """Mean step error over the last ``MEAN_WINDOW`` hops (all of them if fewer) [m]."""
        errors = self.step_errors[-MEAN_WINDOW:]
        return float(np.mean(errors)) if errors.size else math.nan

    @property
    def worst_error(self) -> float:
        """Largest step error [m] (the first step, from the planned take-off, included)."""
        return float(np.max(self.step_errors)) if self.step_errors.size else math.nan

    def hops_to_recover(self, tolerance: float = RECOVERY_TOLERANCE) -> int | None:
        """Most hops any disturbance needed until every later step was within ``tolerance``.

        For each disturbed hop d (the start of the run without disturbances), the smallest
        n such that the steps of hops d + n up to the next disturbance are all within the
        tolerance; None when a run did not complete or never got back.
        """
        errors = self.step_errors
        if not self.completed or errors.size == 0:
            return None
        starts = list(self.disturbed) or [0]
        worst = 0
        for i, d in enumerate(starts):
            end = starts[i + 1] if i + 1 < len(starts) else errors.size
            window = errors[d:end]
            bad = np.nonzero(window > tolerance)[0]
            n = 0 if bad.size == 0 else int(bad[-1]) + 1
            if n >= window.size and window.size > 0 and bad.size:
                return None
            worst = max(worst, n)
        return worst

    def recovered(self, within: int = RECOVERY_HOPS) -> bool:
        """True when the run completed and every disturbance took at most ``within`` hops."""
        recover = self.hops_to_recover()
        return recover is not None and recover <= within

    def summary(self) -> str:
        """One line for a failed check: completed, hops to recover, step errors, failure."""
        failure = self.experiment.simulation.failure
        return (f"completed={self.completed} recover={self.hops_to_recover()} "
                f"errors mm={np.round(1e3 * self.step_errors, 1).tolist()} "
                f"failure={None if failure is None else failure.reason}")

    def row(self) -> dict[str, Any]:
        """The bench's JSON row (mm)."""
        return {
            "name": self.scenario.name,
            "completed": self.completed,
            "mean_error_mm": _mm(self.mean_error),
            "worst_error_mm": _mm(self.worst_error),
            "hops_to_recover": self.hops_to_recover(),
        }


def _mm(value: float) -> float | None:
    return round(1e3 * value, 4) if math.isfinite(value) else None
