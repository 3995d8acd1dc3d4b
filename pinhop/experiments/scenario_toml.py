"""Scenarios from TOML files and mappings: :func:`load_scenario`, :func:`scenario_from_dict`."""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pinhop.control.hopping import ControllerSettings
from pinhop.errors import ConfigurationError
from pinhop.experiments.config import steady_state_config, transition_config
from pinhop.experiments.scenario_types import Scenario, TerrainSurprise
from pinhop.sim.disturbance import Push
from pinhop.sim.ground import GroundParameters
from pinhop.sim.mismatch import RobotMismatch
from pinhop.sim.sensors import SensorModel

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
