"""``pinhop calibrate``: fit the COG ratios alpha, beta, gamma to the paper's section 4.1."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pinhop.calibrate import calibrate, write_urdf_with_ratios
from pinhop.cli.plan import _floats
from pinhop.errors import ConfigurationError
from pinhop.model.robot import load_robot


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``calibrate`` sub-command."""
    parser = subparsers.add_parser(
        "calibrate",
        help="fit alpha, beta, gamma to section 4.1's four numbers (least squares)",
        description=(
            "Fit the COG ratios alpha, beta, gamma so that the flight planner reproduces "
            "T_fl = 0.2 s, theta3dot_td = -0.74 rad/s (n = 2), mu_G = -0.255 kg m^2/s and "
            "T_st = 0.2 s; see pinhop.calibrate for the reading of the paper."
        ),
    )
    parser.add_argument("--urdf", default=None, help="URDF with Table I (default: the shipped one)")
    parser.add_argument("--start", default="0.5,0.5,0.1", metavar="A,B,G",
                        help="initial alpha,beta,gamma (default 0.5,0.5,0.1)")
    parser.add_argument("--write-urdf", metavar="FILE", default=None,
                        help="write a copy of the URDF with the fitted COM origins (5 digits)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the fit and print it."""
    robot = load_robot(args.urdf)
    start = _floats("start", args.start, 3)
    if not all(0.0 < x < 1.0 for x in start):
        raise ConfigurationError(f"start ratios must lie in (0, 1), got {args.start}")
    result = calibrate(robot.params, start=(start[0], start[1], start[2]))
    if args.write_urdf:
        write_urdf_with_ratios(robot.urdf, Path(args.write_urdf), result)
    if args.json:
        print(json.dumps({
            "alpha": result.alpha,
            "beta": result.beta,
            "gamma": result.gamma,
            "predicted": dict(zip(("T_fl", "theta3dot_td", "mu_G", "T_st"), result.predicted,
                                  strict=True)),
            "scaled_residuals": list(result.scaled_residuals),
            "success": result.success,
            "evaluations": result.evaluations,
        }))
    else:
        print(result.table())
        if args.write_urdf:
            print(f"wrote {args.write_urdf}")
    return 0
