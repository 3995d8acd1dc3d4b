"""The ``pinhop`` command line: thin, parses flags, calls the API, prints tables or JSON.

Each sub-command lives in its own module exposing ``register(subparsers)``; the module adds
its parser and sets ``func`` to a callable taking the parsed namespace and returning an
exit code. Errors derived from :class:`pinhop.PinhopError` become one line on stderr and a
non-zero exit code, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from pinhop.errors import PinhopError

#: Sub-command modules, in the order ``--help`` lists them.
_COMMANDS = ("pinhop.cli.info", "pinhop.cli.plan", "pinhop.cli.calibrate", "pinhop.cli.run",
             "pinhop.cli.sweep", "pinhop.cli.map")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available sub-command registered."""
    parser = argparse.ArgumentParser(
        prog="pinhop",
        description="One-legged hopping robot: plan hops from objective locomotion parameters.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True)
    for name in _COMMANDS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # sub-command not written yet
                continue
            raise
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``pinhop`` command; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except PinhopError as exc:
        print(f"pinhop {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"pinhop {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
