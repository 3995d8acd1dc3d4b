"""What a run sub-command prints after its outputs are written."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path


def print_outputs(written: Mapping[str, Sequence[Path]], out: Path) -> None:
    """List the files written into ``out`` (the SVG twins of the PNG figures left out)."""
    print(f"outputs in {out.resolve()}:")
    for paths in written.values():
        for path in paths:
            if path.parent.name == "figures" and path.suffix == ".svg":
                continue
            print(f"  {path}")
