"""The scenario flags of ``pinhop run``: parsing ``--push``, ``--noise``, ``--mismatch``, ...."""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path
from typing import Any

from pinhop.errors import ConfigurationError
from pinhop.experiments.config import ExperimentConfig
from pinhop.experiments.scenario_toml import load_scenario
from pinhop.experiments.scenario_types import Scenario, TerrainSurprise
from pinhop.sim.disturbance import Push
from pinhop.sim.mismatch import RobotMismatch
from pinhop.sim.sensors import SensorModel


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
