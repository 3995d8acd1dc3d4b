"""``pinhop map TABLE --x AXIS --y AXIS --out DIR``: feasibility maps over two axes.

Draws, for each cell of the two chosen input columns, the best entry over the other axes:
its smallest normalised margin, and which constraint binds (PNG and SVG). The drawing
lives outside pinhop (viz, registered under the entry-point group ``pinhop.maps``), so this
command finds it through the entry point and pinhop itself never imports it.
"""

from __future__ import annotations

import argparse
from importlib.metadata import entry_points
from pathlib import Path

from pinhop.errors import ConfigurationError
from pinhop.feasibility.evaluation import INPUT_COLUMNS
from pinhop.feasibility.table import read_table

GROUP = "pinhop.maps"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``map`` sub-command."""
    parser = subparsers.add_parser(
        "map",
        help="draw feasibility maps (margin and binding constraint) over two axes",
        description=__doc__.split("\n\n")[0] if __doc__ else None,
    )
    parser.add_argument("table", type=Path, help="a table written by pinhop sweep")
    parser.add_argument("--x", required=True, choices=INPUT_COLUMNS, metavar="AXIS",
                        help="input column on the horizontal axis, e.g. step_length")
    parser.add_argument("--y", required=True, choices=INPUT_COLUMNS, metavar="AXIS",
                        help="input column on the vertical axis, e.g. velocity")
    parser.add_argument("--out", required=True, type=Path, help="output folder (created)")
    parser.add_argument("--name", default=None, help="file stem (default feasibility_X_Y)")
    parser.set_defaults(func=run)


def _drawer() -> object:
    found = entry_points(group=GROUP)
    for ep in found:
        if ep.name == "feasibility":
            return ep.load()
    raise ConfigurationError(
        f"no map drawer installed (entry point group {GROUP!r}); install pinhop with its viz"
    )


def run(args: argparse.Namespace) -> int:
    """Read the table, draw the maps, print where they are."""
    if args.x == args.y:
        raise ConfigurationError("--x and --y must be two different columns")
    table = read_table(args.table)
    draw = _drawer()
    paths = draw(table, args.x, args.y, args.out, name=args.name)  # type: ignore[operator]
    for path in paths:
        print(path)
    return 0
