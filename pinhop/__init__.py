"""pinhop: a one-legged hopping robot controller planned from objective locomotion parameters.

The names a user needs are importable from here (a flat public surface)::

    import pinhop
    robot = pinhop.load_robot()
    plan = pinhop.plan_flight(robot, pinhop.PAPER_OBJECTIVE, pinhop.PAPER_TAKEOFF,
                              pinhop.PAPER_TOUCHDOWN)
    result = pinhop.run_experiment(pinhop.steady_state_config(hops=20))

The model, the errors and :class:`Shape` load with ``import pinhop``; every other name is
imported on first access (PEP 562), so ``import pinhop`` (or ``pinhop.planning``) never
imports the simulator, and the import arrows stay one way:
model -> planning -> control -> sim -> experiments.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from pinhop.errors import (
    ConfigurationError,
    ContactError,
    InfeasibleHopError,
    ModelError,
    PinhopError,
    SimulationError,
)
from pinhop.model.coordinates import Shape
from pinhop.model.robot import Robot, RobotParameters, load_robot
from pinhop.version import __version__

#: Public name -> the module that defines it (imported on first access).
_LAZY = {
    # planning
    "HopObjective": "pinhop.planning.flight",
    "FootMotion": "pinhop.planning.flight",
    "KickFactors": "pinhop.planning.flight",
    "Clearance": "pinhop.planning.flight",
    "FlightSettings": "pinhop.planning.flight",
    "FlightPlan": "pinhop.planning.flight",
    "plan_flight": "pinhop.planning.flight",
    "PAPER_OBJECTIVE": "pinhop.planning.flight",
    "PAPER_TAKEOFF": "pinhop.planning.flight",
    "PAPER_TOUCHDOWN": "pinhop.planning.flight",
    "HopSpec": "pinhop.planning.sequence",
    "plan_hops": "pinhop.planning.sequence",
    # control
    "HoppingController": "pinhop.control.hopping",
    "ControllerSettings": "pinhop.control.hopping",
    "TrackingGains": "pinhop.control.hopping",
    # simulation
    "Simulator": "pinhop.sim.simulator",
    # experiments
    "ExperimentConfig": "pinhop.experiments.paper",
    "ExperimentResult": "pinhop.experiments.paper",
    "PAPER_HOP": "pinhop.experiments.paper",
    "run_experiment": "pinhop.experiments.paper",
    "steady_state_config": "pinhop.experiments.paper",
    "transition_config": "pinhop.experiments.paper",
}

__all__ = [
    "__version__",
    "Clearance",
    "ConfigurationError",
    "ContactError",
    "ControllerSettings",
    "ExperimentConfig",
    "ExperimentResult",
    "FlightPlan",
    "FlightSettings",
    "FootMotion",
    "HopObjective",
    "HoppingController",
    "HopSpec",
    "InfeasibleHopError",
    "KickFactors",
    "load_robot",
    "ModelError",
    "PAPER_HOP",
    "PAPER_OBJECTIVE",
    "PAPER_TAKEOFF",
    "PAPER_TOUCHDOWN",
    "PinhopError",
    "plan_flight",
    "plan_hops",
    "Robot",
    "RobotParameters",
    "run_experiment",
    "Shape",
    "SimulationError",
    "Simulator",
    "steady_state_config",
    "TrackingGains",
    "transition_config",
]

if TYPE_CHECKING:  # the static view of the lazy names
    from pinhop.control.hopping import ControllerSettings, HoppingController, TrackingGains
    from pinhop.experiments.paper import (
        PAPER_HOP,
        ExperimentConfig,
        ExperimentResult,
        run_experiment,
        steady_state_config,
        transition_config,
    )
    from pinhop.planning.flight import (
        PAPER_OBJECTIVE,
        PAPER_TAKEOFF,
        PAPER_TOUCHDOWN,
        Clearance,
        FlightPlan,
        FlightSettings,
        FootMotion,
        HopObjective,
        KickFactors,
        plan_flight,
    )
    from pinhop.planning.sequence import HopSpec, plan_hops
    from pinhop.sim.simulator import Simulator


def __getattr__(name: str) -> Any:
    """Import a public name's module on first access (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'pinhop' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later accesses skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
