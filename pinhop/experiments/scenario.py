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

import argparse
import dataclasses
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pinhop.control.hopping import ControllerSettings, HoppingController
from pinhop.errors import ConfigurationError
from pinhop.experiments.paper import (
    ExperimentConfig,
    ExperimentResult,
    measure_hops,
    steady_state_config,
    transition_config,
)
from pinhop.model.robot import Robot, load_robot
from pinhop.sim.disturbance import Push, pushes_tuple
from pinhop.sim.ground import GroundParameters
from pinhop.sim.log import TOUCHDOWN, ContactEvent
from pinhop.sim.mismatch import RobotMismatch, perturbed_robot
from pinhop.sim.sensors import SensorModel, with_sensors
from pinhop.sim.simulator import Simulator, event_driven

#: A step within this of the objective counts as recovered [m] (issue 13's 5 mm).
RECOVERY_TOLERANCE = 5e-3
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


# -- parsing: TOML files and command-line flags ------------------------------------------

_EXPERIMENTS = {"steady": steady_state_config, "transition": transition_config}


def _fields(cls: type, table: Mapping[str, Any], where: str) -> dict[str, Any]:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - names)
    if unknown:
        raise ConfigurationError(f"{where}: unknown keys {unknown} (known: {sorted(names)})")
    out = {}
    for key, value in table.items():
        out[key] = tuple(tuple(v) if isinstance(v, list) else v for v in value) \
            if isinstance(value, list) else value
    return out


def _build(cls: type, table: Mapping[str, Any], where: str) -> Any:
    if not isinstance(table, Mapping):
        raise ConfigurationError(f"{where} must be a table, got {table!r}")
    try:
        return cls(**_fields(cls, table, where))
    except TypeError as exc:
        raise ConfigurationError(f"{where}: {exc}") from exc


def scenario_from_dict(data: Mapping[str, Any], where: str = "scenario") -> Scenario:
    """A scenario from a TOML-like mapping (see :func:`load_scenario` for the keys)."""
    known = {"name", "experiment", "hops", "ground", "controller", "push", "sensors",
             "mismatch", "surprise"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigurationError(f"{where}: unknown keys {unknown} (known: {sorted(known)})")
    kind = data.get("experiment", "steady")
    if kind not in _EXPERIMENTS:
        raise ConfigurationError(f"{where}: experiment must be one of {sorted(_EXPERIMENTS)}, "
                                 f"got {kind!r}")
    hops = data.get("hops", 200)
    options: dict[str, Any] = {}
    if "ground" in data:
        ground = dict(data["ground"]) if isinstance(data["ground"], Mapping) else data["ground"]
        if isinstance(ground, Mapping) and "stiffness" in ground:
            # as GroundParameters.critically_damped: the tangential spring follows the normal
            ground.setdefault("tangential_stiffness", ground["stiffness"])
        built = _build(GroundParameters, ground, f"{where}: [ground]")
        options["ground"] = built
        options["friction"] = built.friction
    if "controller" in data:
        options["controller"] = _build(ControllerSettings, data["controller"],
                                       f"{where}: [controller]")
    experiment = _EXPERIMENTS[kind](hops, **options)
    pushes = data.get("push", [])
    if not isinstance(pushes, Sequence):
        raise ConfigurationError(f"{where}: [[push]] must be an array of tables")
    return Scenario(
        name=str(data.get("name", kind)),
        experiment=experiment,
        pushes=tuple(_build(Push, p, f"{where}: [[push]] {i}") for i, p in enumerate(pushes)),
        sensors=_build(SensorModel, data["sensors"], f"{where}: [sensors]")
        if "sensors" in data else None,
        mismatch=_build(RobotMismatch, data["mismatch"], f"{where}: [mismatch]")
        if "mismatch" in data else RobotMismatch(),
        surprise=_build(TerrainSurprise, data["surprise"], f"{where}: [surprise]")
        if "surprise" in data else None,
    )


def load_scenario(path: str | Path) -> Scenario:
    """A scenario from a TOML file.

    Keys: ``name``, ``experiment`` ("steady" or "transition"), ``hops``; tables
    ``[ground]`` (:class:`~pinhop.sim.ground.GroundParameters`), ``[controller]``
    (:class:`~pinhop.control.hopping.ControllerSettings` switches), ``[[push]]``
    (:class:`~pinhop.sim.disturbance.Push`), ``[sensors]``
    (:class:`~pinhop.sim.sensors.SensorModel`), ``[mismatch]``
    (:class:`~pinhop.sim.mismatch.RobotMismatch`), ``[surprise]`` (:class:`TerrainSurprise`),
    each with its fields as keys (SI units, arrays for tuples).
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigurationError(f"--scenario {path}: cannot read it: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"--scenario {path}: not valid TOML: {exc}") from exc
    return scenario_from_dict(data, where=str(path))


def _numbers(flag: str, text: str, count: int | None = None) -> list[float]:
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError as exc:
        raise ConfigurationError(f"{flag} {text!r}: expected comma-separated numbers") from exc
    if count is not None and len(values) != count:
        raise ConfigurationError(f"{flag} {text!r}: expected {count} numbers")
    if not all(math.isfinite(v) for v in values):
        raise ConfigurationError(f"{flag} {text!r}: numbers must be finite")
    return values


def parse_push(text: str) -> Push:
    """``IX,IY@WHEN[/DURATION][#BODY]``: an impulse [N s] at a time or a phase.

    WHEN is a time in seconds (``1.25``) or ``flight:K:F`` / ``stance:K:F`` (F of the way
    through that phase of hop K); DURATION in seconds (default 0.01); BODY ``body``,
    ``upper_leg`` or ``lower_leg``. Example: ``--push 6,0@flight:10:0.5``.
    """
    flag = "--push"
    body = "body"
    if "#" in text:
        text, body = text.split("#", 1)
    if "@" not in text:
        raise ConfigurationError(f"{flag} {text!r}: expected IX,IY@WHEN (e.g. 6,0@flight:10:0.5)")
    impulse, when = text.split("@", 1)
    duration = 0.01
    if "/" in when:
        when, dur = when.split("/", 1)
        duration = _numbers(flag, dur, 1)[0]
    ix, iy = _numbers(flag, impulse, 2)
    parts = when.split(":")
    if len(parts) == 1:
        time = _numbers(flag, parts[0], 1)[0]
        return Push(impulse=(ix, iy), duration=duration, body=body, time=time)
    if len(parts) != 3:
        raise ConfigurationError(f"{flag} {when!r}: WHEN must be a time or PHASE:HOP:FRACTION")
    try:
        hop = int(parts[1])
    except ValueError as exc:
        raise ConfigurationError(f"{flag} {when!r}: the hop must be an integer") from exc
    fraction = _numbers(flag, parts[2], 1)[0]
    return Push(impulse=(ix, iy), duration=duration, body=body, phase=parts[0], hop=hop,
                fraction=fraction)


def _key_values(flag: str, text: str) -> dict[str, str]:
    out = {}
    for item in text.split(";") if ";" in text else text.split(" "):
        item = item.strip()
        if not item:
            continue
        if "=" not in item:
            raise ConfigurationError(f"{flag} {text!r}: expected KEY=VALUE items, got {item!r}")
        key, value = item.split("=", 1)
        out[key.strip()] = value.strip()
    return out


_NOISE_KEYS = {"angle": "angle_noise", "rate": "rate_noise", "foot": "foot_noise",
               "foot_velocity": "foot_velocity_noise", "force": "force_noise",
               "delay": "delay", "period": "sample_period", "seed": "seed",
               "angle_bias": "angle_bias", "rate_bias": "rate_bias", "foot_bias": "foot_bias"}


def parse_noise(text: str) -> SensorModel:
    """The observation model of ``--noise KEY=VALUE;...``.

    E.g. ``angle=5e-3;rate=5e-2;foot=2e-3;delay=2e-3;period=1e-3;seed=1`` (biases as comma
    lists: ``angle_bias=0,1e-3,0``).
    """
    flag = "--noise"
    kwargs: dict[str, Any] = {}
    for key, value in _key_values(flag, text).items():
        if key not in _NOISE_KEYS:
            raise ConfigurationError(f"{flag}: unknown key {key!r} (known: {sorted(_NOISE_KEYS)})")
        name = _NOISE_KEYS[key]
        if name == "seed":
            try:
                kwargs[name] = int(value)
            except ValueError as exc:
                raise ConfigurationError(f"{flag}: seed must be an integer, got {value!r}") \
                    from exc
        elif name.endswith("_bias"):
            kwargs[name] = tuple(_numbers(flag, value))
        else:
            kwargs[name] = _numbers(flag, value, 1)[0]
    return SensorModel(**kwargs)


def parse_mismatch(text: str) -> RobotMismatch:
    """The robot mismatch of ``--mismatch KEY=VALUE;...``.

    Keys: ``body_mass=1.2`` (factor), ``link_mass=0.9`` (every link), ``body_com=0.01,0``
    (m), ``inertia=1.1`` (every link), ``length=1.02`` (both legs), ``effort=0.8`` (knee
    and hip).
    """
    flag = "--mismatch"
    mass = [1.0, 1.0, 1.0]
    inertia = [1.0, 1.0, 1.0]
    com = [(0.0, 0.0), (0.0, 0.0), (0.0, 0.0)]
    length = [1.0, 1.0]
    effort = [1.0, 1.0]
    for key, value in _key_values(flag, text).items():
        if key == "body_mass":
            mass[2] *= _numbers(flag, value, 1)[0]
        elif key == "link_mass":
            factor = _numbers(flag, value, 1)[0]
            mass = [m * factor for m in mass]
        elif key == "body_com":
            offset = _numbers(flag, value)
            if len(offset) == 1:
                offset.append(0.0)
            if len(offset) != 2:
                raise ConfigurationError(f"{flag}: body_com must be X or X,Y [m]")
            com[2] = (offset[0], offset[1])
        elif key == "inertia":
            inertia = [_numbers(flag, value, 1)[0]] * 3
        elif key == "length":
            length = [_numbers(flag, value, 1)[0]] * 2
        elif key == "effort":
            effort = [_numbers(flag, value, 1)[0]] * 2
        else:
            raise ConfigurationError(
                f"{flag}: unknown key {key!r} (known: body_mass, link_mass, body_com, inertia, "
                "length, effort)"
            )
    return RobotMismatch(mass_scale=tuple(mass), inertia_scale=tuple(inertia),  # type: ignore[arg-type]
                         com_offset=tuple(com), length_scale=tuple(length),  # type: ignore[arg-type]
                         effort_scale=tuple(effort))  # type: ignore[arg-type]


def parse_surprise(text: str) -> TerrainSurprise:
    """``HEIGHT[,EVERY[,SEED]]``: an unknown step of HEIGHT [m] every EVERY hops."""
    values = _numbers("--surprise", text)
    if not 1 <= len(values) <= 3:
        raise ConfigurationError(f"--surprise {text!r}: expected HEIGHT[,EVERY[,SEED]]")
    kwargs: dict[str, Any] = {"height": values[0]}
    for name, value in zip(("every", "seed"), values[1:], strict=False):
        if value != int(value):
            raise ConfigurationError(f"--surprise {text!r}: {name} must be an integer")
        kwargs[name] = int(value)
    return TerrainSurprise(**kwargs)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The scenario flags of ``pinhop run``."""
    group = parser.add_argument_group("robustness (issue 13)")
    group.add_argument("--push", action="append", default=[], metavar="IX,IY@WHEN",
                       help="an impulse [N s] on the body over 10 ms at a time [s] or at "
                       "PHASE:HOP:FRACTION, e.g. 6,0@flight:10:0.5 (repeatable)")
    group.add_argument("--noise", default=None, metavar="KEY=VALUE;...",
                       help="observation model, e.g. 'angle=5e-3;rate=5e-2;foot=2e-3;"
                       "delay=2e-3;period=1e-3;seed=1'")
    group.add_argument("--mismatch", default=None, metavar="KEY=VALUE;...",
                       help="simulated robot vs the controller's model, e.g. "
                       "'body_mass=1.2;link_mass=0.9;body_com=0.01'")
    group.add_argument("--surprise", default=None, metavar="HEIGHT[,EVERY[,SEED]]",
                       help="a ground believed flat that steps by +-HEIGHT every EVERY hops")
    group.add_argument("--scenario", default=None, type=Path, metavar="FILE.toml",
                       help="a scenario file (pushes, sensors, mismatch, ground, ...); the "
                       "flags above add to it")


def scenario_from_args(args: argparse.Namespace, config: ExperimentConfig) -> Scenario | None:
    """The scenario the flags ask for (None: none of them given, run ``config`` as it is)."""
    given = (args.push or args.noise is not None or args.mismatch is not None
             or args.surprise is not None or args.scenario is not None)
    if not given:
        return None
    if args.scenario is not None:
        scenario = load_scenario(args.scenario)
    else:
        scenario = Scenario(name=config.name, experiment=config)
    changes: dict[str, Any] = {}
    if args.push:
        changes["pushes"] = scenario.pushes + tuple(parse_push(p) for p in args.push)
    if args.noise is not None:
        changes["sensors"] = parse_noise(args.noise)
    if args.mismatch is not None:
        changes["mismatch"] = parse_mismatch(args.mismatch)
    if args.surprise is not None:
        changes["surprise"] = parse_surprise(args.surprise)
    return dataclasses.replace(scenario, **changes)
