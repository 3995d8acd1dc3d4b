"""``pinhop calibrate``: fit the COG ratios alpha, beta, gamma to the paper's section 4.1."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from pinhop.calibrate import calibrate, write_urdf_with_ratios
from pinhop.cli.plan import _floats
from pinhop.errors import ConfigurationError
from pinhop.model.robot import load_robot
from pinhop.validation import writable_folder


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


def _target(text: str) -> Path:
    """The checked ``--write-urdf`` path: a file name in an existing, writable folder."""
    if not text.strip():
        raise ConfigurationError("--write-urdf must name a file, got an empty string")
    path = Path(text)
    if path.is_dir() or text.endswith(("/", os.sep)):
        raise ConfigurationError(f"--write-urdf {text}: is a folder; give a file name")
    folder = path.parent
    if not folder.is_dir():
        raise ConfigurationError(
            f"--write-urdf {text}: the folder {folder} does not exist (it is not created)"
        )
    if path.exists() and not os.access(path, os.W_OK):
        raise ConfigurationError(f"--write-urdf {text}: the file exists and is not writable")
    writable_folder(folder, f"--write-urdf {text}")
    return path


def run(args: argparse.Namespace) -> int:
    """Run the fit and print it."""
    target = _target(args.write_urdf) if args.write_urdf is not None else None
    start = _floats("start", args.start, 3)
    if not all(0.0 < x < 1.0 for x in start):
        raise ConfigurationError(f"start ratios must lie in (0, 1), got {args.start}")
    robot = load_robot(args.urdf)
    result = calibrate(robot.params, start=(start[0], start[1], start[2]))
    if target is not None:
        try:
            write_urdf_with_ratios(robot.urdf, target, result)
        except OSError as exc:
            raise ConfigurationError(
                f"--write-urdf {target}: cannot write: {exc.strerror or exc}"
            ) from None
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
