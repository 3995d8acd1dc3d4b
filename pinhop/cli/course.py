"""``pinhop run course FILE.toml --out DIR``: a terrain course, hops chosen, run and reported.

Called by :mod:`pinhop.cli.run` (which owns the ``run`` parser); the logic is here. A course
no sequence of feasible hops can cross is refused before the run (exit 2, one line naming
the hop and the constraint); a run that does not complete exits 1 with its outputs written.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pinhop.cli.report import print_outputs
from pinhop.errors import ConfigurationError, SimulationError
from pinhop.experiments.course import builtin_courses, load_course, run_course
from pinhop.experiments.outputs import write_outputs


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The course's own arguments on the ``run`` parser."""
    parser.add_argument(
        "course_file", nargs="?", default=None,
        help="with 'course': the course TOML file, or a built-in name ("
        + ", ".join(builtin_courses()) + ")",
    )
    parser.add_argument(
        "--controller", choices=("pinhop", "raibert"), default="pinhop",
        help="with 'course': pinhop's controller or the Raibert-style baseline",
    )


def run(args: argparse.Namespace) -> int:
    """Choose the hops, run, write the outputs, print the table."""
    if not args.course_file:
        raise ConfigurationError("run course needs a course file: pinhop run course FILE.toml")
    course = load_course(args.course_file)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigurationError(f"--out {args.out}: cannot create the folder: {exc}") from exc
    baseline = None
    if args.controller == "raibert":
        from pinhop.control.raibert import raibert_for_schedule

        baseline = raibert_for_schedule
    result = run_course(course, baseline=baseline, progress=False if args.quiet else None)
    try:
        written = write_outputs(result, out, plugins=not args.no_viz)
    except OSError as exc:
        raise SimulationError(
            f"the run finished but writing into {args.out} failed: {exc}"
        ) from exc
    if args.json:
        print(json.dumps(result.summary(), allow_nan=False))
    else:
        print(result.table())
        print_outputs(written, Path(args.out))
    return 0 if result.ok else 1
