"""``pinhop info``: the robot's parameters as read from the URDF, and the simulation backend."""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict

from pinhop.model.robot import load_robot
from pinhop.sim import native


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``info`` sub-command."""
    parser = subparsers.add_parser("info", help="print the robot parameters read from the URDF")
    parser.add_argument("--urdf", default=None, help="URDF to load (default: the shipped one)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Load the robot and print its parameters."""
    robot = load_robot(args.urdf)
    reason = native.unavailable_reason()
    if args.json:
        print(json.dumps({
            "urdf": str(robot.urdf), **asdict(robot.params),
            "native_backend": reason is None, "native_backend_reason": reason,
        }))
    else:
        print(robot)
        print("native backend: " + ("available" if reason is None else f"unavailable ({reason})"))
    return 0
