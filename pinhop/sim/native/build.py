"""Kept so that ``python -m pinhop.sim.native.build`` still rebuilds in place.

The build of every native library is :mod:`pinhop.native.build`
(``python -m pinhop.native.build``); this module re-exports its names for the simulator's
library.
"""

from __future__ import annotations

from pinhop.native.build import FASTLOOP, HEADER_NAME, NativeBuildError, build, main

__all__ = ["FASTLOOP", "HEADER_NAME", "LIBRARY_NAME", "NativeBuildError", "build", "main",
           "source_hash"]

#: File name of the simulator's compiled library.
LIBRARY_NAME = FASTLOOP.file_name


def source_hash() -> str:
    """The hash the simulator's library must carry (its sources, layout and flags)."""
    return FASTLOOP.source_hash()


if __name__ == "__main__":
    raise SystemExit(main())
