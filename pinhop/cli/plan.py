"""``pinhop plan``: plan one flight (section 3.2.3) from flags or a TOML file.

Angles are in degrees at this edge, everything else in SI units; section 4.1 is the default
case. A TOML file uses the flags' long names with underscores as keys, e.g.::

    velocity = 1.2
    step_length = 0.45
    takeoff = [42, -9.5, 90]        # theta12, theta23, theta3 [deg]
    touchdown = [44, -42.5, 80]
    foot_velocity = [-1, 0]         # or kick = [k1, k2, k3, k4]
    clearance = 0.05
    clearance_time = "apex"         # "midpoint", "apex" or a fraction of T_fl
    update = "paper"
    passes = 2

Flags given on the command line override the file.
"""

from __future__ import annotations

import argparse
import json
import math
import tomllib
from pathlib import Path
from typing import Any

from pinhop.errors import ConfigurationError
from pinhop.feasibility.guard import request_spec, require_feasible
from pinhop.model.coordinates import Shape
from pinhop.model.robot import load_robot
from pinhop.planning.flight import (
    Clearance,
    FlightPlan,
    FlightSettings,
    FootMotion,
    HopObjective,
    KickFactors,
    plan_flight,
)
from pinhop.validation import read_text

#: name -> (number of values, help); values are floats, or lists of floats.
_VECTOR_OPTIONS = {
    "takeoff": (3, "take-off shape theta12,theta23,theta3 [deg], each in [-360, 360] "
                   "(default 42,-9.5,90)"),
    "touchdown": (3, "touch-down shape theta12,theta23,theta3 [deg], each in [-360, 360] "
                     "(default 44,-42.5,80)"),
    "takeoff_foot": (2, "take-off foot position x,y [m], each in [-1e4, 1e4] (default 0,0)"),
    "foot_velocity": (2, "touch-down foot velocity Xdot_F,Ydot_F [m/s], each in [-50, 50] "
                         "(default -1,0)"),
    "foot_acceleration": (2, "touch-down foot acceleration [m/s^2], each in [-1000, 1000] "
                             "(default 0,-2g)"),
    "kick": (4, "kick factors k1,k2,k3,k4, each in [-100, 100], instead of the foot "
                "velocity/acceleration (section 4.1: -1,0,0,2)"),
}
_SCALAR_OPTIONS = {
    "velocity": "forward velocity nu [m/s], in (0, 1e10] (default 1; what the robot can do "
                "is checked separately, see --allow-infeasible)",
    "step_length": "step length lambda [m], in (0, 5] (default 0.4)",
    "step_height": "stepping height delta [m], in [-2, 2] (default 0)",
    "clearance": "foot height at t* above the take-off foot [m], in [0, 2] (default 0.05)",
    "tolerance": "stop when |theta3_real - theta3_td| < this [rad], in (0, 0.1] "
                 "(default 1e-6)",
    "ground_tolerance": "allowed dip of the foot below the ground [m], in [0, 0.1] "
                        "(default 0.001)",
}
#: name -> (low, high, low excluded): the ranges the planner is meant for (SI, degrees).
_RANGES: dict[str, tuple[float, float, bool]] = {
    "takeoff": (-360.0, 360.0, False),
    "touchdown": (-360.0, 360.0, False),
    "takeoff_foot": (-1e4, 1e4, False),
    "foot_velocity": (-50.0, 50.0, False),
    "foot_acceleration": (-1000.0, 1000.0, False),
    "kick": (-100.0, 100.0, False),
    # the planner's arithmetic stays finite to ~1e100 m/s; the robot's limits are the
    # feasibility guard's (pinhop.feasibility), not a range
    "velocity": (0.0, 1e10, True),
    "step_length": (0.0, 5.0, True),
    "step_height": (-2.0, 2.0, False),
    "clearance": (0.0, 2.0, False),
    "tolerance": (0.0, 0.1, True),
    "ground_tolerance": (0.0, 0.1, False),
    "passes": (1.0, 1000.0, False),
}
_DEFAULTS: dict[str, Any] = {
    "velocity": 1.0,
    "step_length": 0.4,
    "step_height": 0.0,
    "takeoff": [42.0, -9.5, 90.0],
    "touchdown": [44.0, -42.5, 80.0],
    "takeoff_foot": [0.0, 0.0],
    "clearance": 0.05,
    "clearance_time": "midpoint",
    "update": "secant",
}
_CHOICES = {
    "update": ("secant", "paper"),
    "zeta3_star": ("approx", "previous"),
}
_KEYS = (
    set(_VECTOR_OPTIONS) | set(_SCALAR_OPTIONS) | set(_CHOICES) | {"clearance_time", "passes"}
)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``plan`` sub-command."""
    parser = subparsers.add_parser(
        "plan",
        help="plan one flight (section 3.2.3); section 4.1 by default",
        description=__doc__.split("\n\n")[0] if __doc__ else None,
    )
    parser.add_argument("--toml", metavar="FILE", help="read the inputs from a TOML file")
    for name, help_text in _SCALAR_OPTIONS.items():
        parser.add_argument("--" + name.replace("_", "-"), dest=name, metavar="X", help=help_text)
    for name, (_, help_text) in _VECTOR_OPTIONS.items():
        parser.add_argument(
            "--" + name.replace("_", "-"), dest=name, metavar="A,B,...", help=help_text
        )
    parser.add_argument(
        "--clearance-time", dest="clearance_time", metavar="WHEN",
        help="t*: 'midpoint' (T_fl/2, default), 'apex' (eq. 19) or a fraction of T_fl in "
        "(0, 1)",
    )
    parser.add_argument("--update", dest="update", metavar="RULE",
                        help="theta3dot_td update: 'secant' (default) or 'paper'")
    parser.add_argument("--passes", dest="passes", metavar="N",
                        help="most passes, 1 to 1000 (default 2 for paper, 12 for secant)")
    parser.add_argument("--zeta3-star", dest="zeta3_star", metavar="HOW",
                        help="zeta3* in the pull-up: 'approx' (paper, default) or 'previous'")
    parser.add_argument("--urdf", default=None, help="URDF to load (default: the shipped one)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--allow-infeasible", action="store_true",
        help="plan a hop that violates the robot's limits (default: refuse it, exit 2)",
    )

    parser.set_defaults(func=run)


def _floats(name: str, value: Any, count: int | None = None) -> list[float]:
    items: list[Any]
    if isinstance(value, str):
        items = [v for v in value.replace(" ", "").split(",") if v != ""]
    elif isinstance(value, list | tuple):
        items = list(value)
    else:
        items = [value]
    out = []
    for item in items:
        try:
            number = float(item)
        except (TypeError, ValueError):
            raise ConfigurationError(f"{name}: {item!r} is not a number") from None
        if isinstance(item, bool) or not math.isfinite(number):
            raise ConfigurationError(f"{name}: {item!r} is not a finite number")
        out.append(number)
    if count is not None and len(out) != count:
        raise ConfigurationError(f"{name} needs {count} comma-separated numbers, got {len(out)}")
    if name in _RANGES:
        low, high, low_open = _RANGES[name]
        for number in out:
            if number < low or (low_open and number == low) or number > high:
                where = f"({low:g}, {high:g}]" if low_open else f"[{low:g}, {high:g}]"
                raise ConfigurationError(f"{name}: {number:g} is outside {where}")
    return out


def _inputs(args: argparse.Namespace) -> dict[str, Any]:
    values: dict[str, Any] = dict(_DEFAULTS)
    if args.toml:
        path = Path(args.toml)
        try:
            table = tomllib.loads(read_text(path, "TOML file"))
        except tomllib.TOMLDecodeError as exc:
            raise ConfigurationError(f"{path} is not valid TOML: {exc}") from None
        unknown = sorted(set(table) - _KEYS)
        if unknown:
            raise ConfigurationError(
                f"{path}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(_KEYS))}"
            )
        values.update(table)
    for key in _KEYS:
        given = getattr(args, key, None)
        if given is not None:
            values[key] = given
    return values


def build_request(args: argparse.Namespace, gravity: float) -> dict[str, Any]:
    """The keyword arguments of :func:`plan_flight` (without the robot) from the CLI inputs.

    Args:
        args: The parsed command line.
        gravity: The robot's g [m/s^2] (the default touch-down foot acceleration is -2 g).
    """
    v = _inputs(args)
    objective = HopObjective(
        _floats("velocity", v["velocity"], 1)[0],
        _floats("step_length", v["step_length"], 1)[0],
        _floats("step_height", v["step_height"], 1)[0],
    )
    takeoff = Shape.from_degrees(*_floats("takeoff", v["takeoff"], 3))
    touchdown = Shape.from_degrees(*_floats("touchdown", v["touchdown"], 3))
    foot = _floats("takeoff_foot", v["takeoff_foot"], 2)
    motion: FootMotion | KickFactors | None = None
    if "kick" in v:
        if "foot_velocity" in v or "foot_acceleration" in v:
            raise ConfigurationError(
                "give either kick factors or the foot velocity/acceleration, not both"
            )
        motion = KickFactors(*_floats("kick", v["kick"], 4))
    elif "foot_velocity" in v or "foot_acceleration" in v:
        xd, yd = _floats("foot_velocity", v.get("foot_velocity", [-1.0, 0.0]), 2)
        xdd, ydd = _floats(
            "foot_acceleration", v.get("foot_acceleration", [0.0, -2.0 * gravity]), 2
        )
        motion = FootMotion(xd, yd, xdd, ydd)
    when: Any = v["clearance_time"]
    if not (isinstance(when, str) and when in ("midpoint", "apex")):
        try:
            when = float(when)
        except (TypeError, ValueError):
            when = math.nan
        if isinstance(v["clearance_time"], bool) or not 0.0 < when < 1.0:
            raise ConfigurationError(
                "clearance_time must be 'midpoint', 'apex' or a fraction of T_fl in (0, 1), "
                f"got {v['clearance_time']!r}"
            )
    clearance = Clearance(_floats("clearance", v["clearance"], 1)[0], when)
    settings_kwargs: dict[str, Any] = {}
    for key in ("update", "zeta3_star"):
        if key in v:
            if not isinstance(v[key], str) or v[key] not in _CHOICES[key]:
                raise ConfigurationError(
                    f"{key} must be one of {', '.join(_CHOICES[key])}, got {v[key]!r}"
                )
            settings_kwargs[key] = v[key]
    if "passes" in v:
        passes = _floats("passes", v["passes"], 1)[0]
        if passes != int(passes) or passes < 1:
            raise ConfigurationError(f"passes must be a positive integer, got {v['passes']!r}")
        settings_kwargs["max_passes"] = int(passes)
    for key in ("tolerance", "ground_tolerance"):
        if key in v:
            settings_kwargs[key] = _floats(key, v[key], 1)[0]
    return {
        "objective": objective,
        "takeoff": takeoff,
        "touchdown": touchdown,
        "foot_motion": motion,
        "clearance": clearance,
        "settings": FlightSettings(**settings_kwargs),
        "takeoff_foot": (foot[0], foot[1]),
    }


def plan_to_json(plan: FlightPlan) -> dict[str, Any]:
    """The plan's main numbers as a JSON-ready dict (SI units, radians)."""
    return {
        "T_fl": plan.T_fl,
        "Ydot_G_to": plan.Ydot_G_to,
        "hop_height": plan.hop_height,
        "mu_G": plan.mu_G,
        "theta3dot_td": plan.theta3dot_td,
        "passes": plan.passes,
        "residual": plan.residual,
        "converged": plan.converged,
        "K12": plan.K12,
        "K23": plan.K23,
        "t_star": plan.t_star,
        "foot_apex": plan.foot_apex,
        "foot_apex_time": plan.foot_apex_time,
        "foot_min": plan.foot_min,
        "foot_min_time": plan.foot_min_time,
        "theta3_touchdown_real": plan.theta3_touchdown_real,
        "history": [h._asdict() for h in plan.history],
    }


def run(args: argparse.Namespace) -> int:
    """Plan the flight and print it."""
    robot = load_robot(args.urdf)
    request = build_request(args, robot.params.gravity)
    plan = plan_flight(robot, **request)
    if not args.allow_infeasible:  # the robot's limits (pinhop.feasibility.guard)
        require_feasible(robot, request_spec(request))
    if args.json:
        print(json.dumps(plan_to_json(plan)))
        return 0
    obj = request["objective"]
    to, td = request["takeoff"].degrees(), request["touchdown"].degrees()
    print(
        f"hop: nu = {obj.velocity:g} m/s, lambda = {obj.step_length:g} m, "
        f"delta = {obj.step_height:g} m; take-off ({to[0]:g}, {to[1]:g}, {to[2]:g}) deg, "
        f"touch-down ({td[0]:g}, {td[1]:g}, {td[2]:g}) deg; "
        f"update {request['settings'].update}"
    )
    print(plan.summary())
    return 0
