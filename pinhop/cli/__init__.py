"""The ``pinhop`` command line: thin, parses flags, calls the API, prints tables or JSON.

Each sub-command lives in its own module exposing ``register(subparsers)``; the module adds
its parser and sets ``func`` to a callable taking the parsed namespace and returning an
exit code. Errors derived from :class:`pinhop.PinhopError` become one line on stderr and a
non-zero exit code, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import re
import signal
import sys
import threading
from collections.abc import Callable
from typing import NoReturn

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
    for name, sub in subparsers.choices.items():
        sub.error = _one_line_error(name)  # type: ignore[method-assign]
    parser.error = _one_line_error("")  # type: ignore[method-assign]
    return parser


def _one_line_error(command: str) -> Callable[[str], NoReturn]:
    """A sub-command parser's ``error``: one line on stderr (no usage block), exit 2."""

    def error(message: str) -> NoReturn:
        prog = f"pinhop {command}" if command else "pinhop"
        print(f"{prog}: error: {message} (see {prog} --help)", file=sys.stderr)
        sys.exit(2)

    return error


#: A value that argparse would take for an option although it is a number (list) like
#: ``-1,0`` or ``-1e-3``.
_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d)[\d.,eE+\- ]*$")


def _value_options(parser: argparse.ArgumentParser) -> set[str]:
    """The long options, of ``parser`` and its sub-commands, that take one value."""
    found: set[str] = set()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                found |= _value_options(sub)
        elif action.nargs is None and action.option_strings:
            found |= {o for o in action.option_strings if o.startswith("--")}
    return found


def join_negative_values(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """``--opt -1,0`` -> ``--opt=-1,0`` for options taking a value, as ``--help`` shows them.

    argparse reads a token starting with ``-`` that is not a plain negative number as an
    option, so ``--foot-velocity -1,0`` would fail with "expected one argument".
    """
    options = _value_options(parser)
    out: list[str] = []
    i = 0
    while i < len(argv):
        token = argv[i]
        if token == "--":
            out.extend(argv[i:])
            break
        if token in options and i + 1 < len(argv) and _NEGATIVE_VALUE.match(argv[i + 1]):
            out.append(f"{token}={argv[i + 1]}")
            i += 2
            continue
        out.append(token)
        i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``pinhop`` command; returns the process exit code."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(join_negative_values(parser, argv))
    previous = None
    if threading.current_thread() is threading.main_thread():
        # SIGTERM as Ctrl-C: exceptions unwind, so atomic writes remove their temporary file
        previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return int(args.func(args) or 0)
    except PinhopError as exc:
        print(f"pinhop {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        name = str(exc) or "SIGINT"
        print(f"pinhop {args.command}: interrupted ({name})", file=sys.stderr)
        return 143 if name == "SIGTERM" else 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt("SIGTERM")


if __name__ == "__main__":
    sys.exit(main())
