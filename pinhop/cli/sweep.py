"""``pinhop sweep FILE.toml --out TABLE.parquet``: the feasibility table of section 3.4.

Evaluates every candidate hop of the sweep file (a grid or a seeded random sample, see
:mod:`pinhop.feasibility.sweep`) on all cores, or on a Dask cluster with ``--scheduler``,
and writes one Parquet table. Ctrl-C keeps the finished chunks; the same command resumes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pinhop.feasibility.sweep import SweepInterrupted, SweepSpec, run_sweep


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``sweep`` sub-command."""
    parser = subparsers.add_parser(
        "sweep",
        help="evaluate a grid or sample of candidate hops into a feasibility table",
        description=__doc__.split("\n\n")[0] if __doc__ else None,
    )
    parser.add_argument("spec", type=Path, help="the sweep file (TOML)")
    parser.add_argument("--out", required=True, type=Path, help="the table to write (*.parquet)")
    parser.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: all cores)"
    )
    parser.add_argument(
        "--scheduler", default=None, metavar="tcp://HOST:8786",
        help="run the chunks on this Dask scheduler instead (needs pinhop[cluster])",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the sweep and say what was written."""
    spec = SweepSpec.from_toml(args.spec)
    try:
        report = run_sweep(
            spec, args.out, workers=args.workers, scheduler=args.scheduler,
            progress=False if args.quiet else None,
        )
    except SweepInterrupted as exc:
        print(f"pinhop sweep: {exc}", file=sys.stderr)
        return 130
    rate = report.rows / report.seconds if report.seconds > 0 and report.chunks_computed else 0.0
    print(
        f"{report.rows} candidates ({report.feasible} feasible) in {report.path}; "
        f"{report.chunks_computed} chunks computed, {report.chunks_reused} reused, "
        f"{report.seconds:.1f} s" + (f" ({rate:.0f} evaluations/s)" if rate else "")
    )
    return 0
