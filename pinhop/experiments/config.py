"""The paper's experiment configurations: :class:`ExperimentConfig`, sections 4.1 and 4.2.

* :func:`steady_state_config` -- section 4.1: nu = 1 m/s, lambda = 0.4 m, delta = 0, the paper's
  take-off and touch-down shapes, hop after hop;
* :func:`transition_config` -- section 4.2: a first hop as in 4.1, the next with step length and
  velocity +20 % in one hop, then steady at the new values.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from pinhop.control.hopping import ControllerSettings
from pinhop.deprecation import deprecated_alias
from pinhop.errors import ConfigurationError
from pinhop.planning.flight import PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN, HopObjective
from pinhop.planning.limits import DEFAULT_FRICTION
from pinhop.planning.sequence import HopSpec
from pinhop.sim.ground import GroundParameters
from pinhop.sim.simulator import DEFAULT_DT_FLIGHT, DEFAULT_DT_STANCE
from pinhop.sim.terrain import FlatTerrain, Terrain
from pinhop.validation import check_fields

#: Section 4.1's hop: objectives, shapes, default foot motion and clearance.
PAPER_HOP = HopSpec(objective=PAPER_OBJECTIVE, takeoff=PAPER_TAKEOFF, touchdown=PAPER_TOUCHDOWN)


@dataclass(frozen=True)
class ExperimentConfig:
    """Everything that defines a closed-loop run.

    Attributes:
        name: Short name ("steady", "transition", ...).
        hops: The flights to execute, in order; the run ends at the last one's touch-down.
        controller: Controller settings (gains, feed-forward, truncation).
        ground: Parameters of the simulated ("real") ground.
        terrain: Terrain height profile.
        dt_flight: Integrator step in flight [s].
        dt_stance: Integrator step in stance [s].
        friction: Friction coefficient used for the per-hop friction margins [-]; the
            simulated ground's own coefficient is ``ground.friction``.
    """

    name: str
    hops: tuple[HopSpec, ...]
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    ground: GroundParameters = field(default_factory=GroundParameters)
    terrain: Terrain = field(default_factory=FlatTerrain)
    dt_flight: float = DEFAULT_DT_FLIGHT
    dt_stance: float = DEFAULT_DT_STANCE
    friction: float = DEFAULT_FRICTION

    def __post_init__(self) -> None:
        """Reject an empty hop list, foreign hop objects, wrong types and bad numbers."""
        if not isinstance(self.name, str) or not self.name:
            raise ConfigurationError(
                f"experiment name must be a non-empty string, got {self.name!r}"
            )
        if isinstance(self.hops, list):  # a list of hops is as good as a tuple
            object.__setattr__(self, "hops", tuple(self.hops))
        if not isinstance(self.hops, tuple):
            raise ConfigurationError(
                f"experiment '{self.name}': hops must be a tuple of HopSpec, "
                f"got {type(self.hops).__name__}"
            )
        check_fields(self)  # controller, ground: their classes; dt, friction: numbers
        if not callable(getattr(self.terrain, "height", None)):
            raise ConfigurationError(
                f"experiment '{self.name}': terrain must be a Terrain (with height(x)), "
                f"got {type(self.terrain).__name__}"
            )
        if not self.hops:
            raise ConfigurationError(f"experiment '{self.name}' needs at least one hop")
        for k, hop in enumerate(self.hops):
            if not isinstance(hop, HopSpec):
                raise ConfigurationError(
                    f"experiment '{self.name}': hops[{k}] must be a HopSpec, "
                    f"got {type(hop).__name__}"
                )
        for name in ("dt_flight", "dt_stance", "friction"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigurationError(
                    f"experiment '{self.name}': {name} must be a positive number, got {value!r}"
                )

    def settings_dict(self) -> dict:
        """The settings as plain JSON-ready values (SI units, radians)."""
        return {
            "name": self.name,
            "hop_count": len(self.hops),
            "hops": [
                {
                    "velocity": h.objective.velocity,
                    "step_length": h.objective.step_length,
                    "step_height": h.objective.step_height,
                    "takeoff": [h.takeoff.theta12, h.takeoff.theta23, h.takeoff.theta3],
                    "touchdown": [h.touchdown.theta12, h.touchdown.theta23, h.touchdown.theta3],
                }
                for h in self.hops
            ],
            "controller": asdict(self.controller),
            "ground": asdict(self.ground),
            "terrain": repr(self.terrain),
            "friction_for_margins": self.friction,
            "dt_flight": self.dt_flight,
            "dt_stance": self.dt_stance,
        }


#: Most hops of :func:`steady_state_config` and :func:`transition_config` (a run of 1e6
#: hops simulates about 4.5 days; beyond, the hop list alone would take gigabytes).
MAX_HOPS = 1_000_000


def steady_state_config(hops: int = 20, **kwargs: object) -> ExperimentConfig:
    """The configuration of section 4.1: ``hops`` identical hops at 1 m/s, 0.4 m, 0 m."""
    if isinstance(hops, bool) or not isinstance(hops, int) or not 1 <= hops <= MAX_HOPS:
        raise ConfigurationError(f"hops must be an integer in [1, {MAX_HOPS}], got {hops!r}")
    return ExperimentConfig(name="steady", hops=(PAPER_HOP,) * hops, **kwargs)  # type: ignore[arg-type]


def transition_config(hops: int = 20, factor: float = 1.2, **kwargs: object) -> ExperimentConfig:
    """The configuration of section 4.2: one hop as 4.1, then step and velocity x ``factor``."""
    if isinstance(hops, bool) or not isinstance(hops, int) or not 2 <= hops <= MAX_HOPS:
        raise ConfigurationError(
            f"the transition needs an integer number of hops in [2, {MAX_HOPS}], got {hops!r}"
        )
    if not (math.isfinite(factor) and factor > 0.0):
        raise ConfigurationError(f"factor must be positive, got {factor}")
    o = PAPER_OBJECTIVE
    changed = HopSpec(
        objective=HopObjective(factor * o.velocity, factor * o.step_length, o.step_height),
        takeoff=PAPER_TAKEOFF,
        touchdown=PAPER_TOUCHDOWN,
    )
    return ExperimentConfig(
        name="transition", hops=(PAPER_HOP,) + (changed,) * (hops - 1), **kwargs  # type: ignore[arg-type]
    )


#: Deprecated names (they read as computations but return a configuration), kept one release.
steady_state = deprecated_alias(steady_state_config, "steady_state")
transition = deprecated_alias(transition_config, "transition")
