"""Robustness scenarios: the paper's runs with pushes, a wrong model, another ground, noise.

A :class:`Scenario` is an :class:`~pinhop.experiments.paper.ExperimentConfig` (the hops, the
controller, the "real" ground) plus what the controller does not know:

* ``pushes``: external forces (:class:`~pinhop.sim.disturbance.Push`);
* ``sensors``: the observation model (:class:`~pinhop.sim.sensors.SensorModel`);
* ``mismatch``: how the simulated robot differs from the controller's model
  (:class:`~pinhop.sim.mismatch.RobotMismatch`; the controller keeps the nominal one);
* ``surprise``: a ground the controller believes flat that steps up or down by an unknown
  height every few hops (:class:`TerrainSurprise`).

:func:`run_scenario` runs it and measures the steps (:class:`ScenarioResult`). A run ends
2 ms after the last touch-down (``pinhop run`` logs 20 ms): the controller has no plan for
the stance after its last hop and holds its posture, and a robot stopped dead from 1 m/s
in that posture slides more than the 2 mm failure limit on a ground of friction 0.3 (it
did, 2.01 mm, after 200 good hops), which is not what a scenario measures. Scenarios
come from Python, from a TOML file (:func:`load_scenario`) or from ``pinhop run``'s flags
``--push``, ``--noise``, ``--mismatch``, ``--surprise`` and ``--scenario``
(:func:`add_arguments`, :func:`scenario_from_args`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from pinhop.control.hopping import HoppingController
from pinhop.experiments.config import (  # noqa: F401 - re-exported
    ExperimentConfig,
    steady_state_config,
    transition_config,
)
from pinhop.experiments.metrics import measure_hops
from pinhop.experiments.result import ExperimentResult
from pinhop.experiments.scenario_flags import (  # noqa: F401 - re-exported
    _NOISE_KEYS,
    _key_values,
    _numbers,
    add_arguments,
    parse_mismatch,
    parse_noise,
    parse_push,
    parse_surprise,
    scenario_from_args,
)
from pinhop.experiments.scenario_toml import (  # noqa: F401 - re-exported
    _EXPERIMENTS,
    _build,
    _fields,
    load_scenario,
    scenario_from_dict,
)
from pinhop.experiments.scenario_types import (  # noqa: F401 - re-exported
    MEAN_WINDOW,
    RECOVERY_TOLERANCE,
    Scenario,
    ScenarioResult,
    SurpriseSteps,
    TerrainSurprise,
    _mm,
)
from pinhop.model.robot import Robot, load_robot
from pinhop.sim.log import TOUCHDOWN, ContactEvent
from pinhop.sim.mismatch import perturbed_robot
from pinhop.sim.sensors import with_sensors
from pinhop.sim.simulator import Simulator, event_driven


def run_scenario(scenario: Scenario, robot: Robot | None = None, progress: bool | None = None,
                 backend: str = "auto") -> ScenarioResult:
    """Run ``scenario``: the controller on the nominal robot, the simulator on the real one."""
    nominal = robot if robot is not None else load_robot()
    real = perturbed_robot(nominal, scenario.mismatch)
    config = scenario.experiment
    terrain = config.terrain
    steps = None
    if scenario.surprise is not None:
        terrain = steps = scenario.surprise.terrain()
        config = dataclasses.replace(config, terrain=terrain)
    planner = HoppingController(nominal, list(config.hops), config.controller)
    controller = with_sensors(planner, scenario.sensors)
    q0, v0 = planner.initial_state()
    sim = Simulator(real, ground=config.ground, terrain=terrain, dt_flight=config.dt_flight,
                    dt_stance=config.dt_stance, progress=progress, backend=backend,
                    pushes=scenario.pushes)
    estimate = sum(h.objective.step_length / h.objective.velocity for h in config.hops)
    settle = 0.002  # s after the last touch-down: the held posture is no stance plan
    seen = [0]

    @event_driven
    def stop(observation: object, events: Sequence[ContactEvent]) -> float | bool:
        if steps is not None:  # place the next riser from the foothold just found
            touchdowns = [e for e in events if e.kind == TOUCHDOWN]
            if touchdowns and len(touchdowns) > seen[0]:
                seen[0] = len(touchdowns)
                steps.touchdown(len(touchdowns) - 1, float(touchdowns[-1].foot[0]))
        record = planner.records[-1] if planner.records else None
        if planner.done and record is not None and record.touchdown_time is not None:
            return record.touchdown_time + settle
        return False

    result = sim.run(controller, q0, v0, 3.0 * estimate + 1.0, stop=stop)
    records = tuple(planner.records)
    hops = measure_hops(real, result.log, records, config.friction)
    experiment = ExperimentResult(config=config, robot=real, simulation=result, records=records,
                                  hops=hops)
    errors = np.array([abs(h.step_length - h.step_length_planned) for h in hops])
    disturbed = scenario.disturbed_hops()
    for push in scenario.pushes:  # a time push hits the hop in the air or landing next
        if push.time is not None:
            later = [h.index for h in hops if h.touchdown_time >= push.time]
            if later:
                disturbed.append(later[0])
    return ScenarioResult(scenario, experiment, errors, tuple(sorted(set(disturbed))))
