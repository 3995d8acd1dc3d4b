"""Locations of the files pinhop ships, found from this file, never from the working directory."""

from __future__ import annotations

from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent


def urdf_path() -> Path:
    """Return the path of ``planar_hopper.urdf``.

    In an installed wheel the URDF lives in ``pinhop/data/`` (the build copies it there);
    in a source checkout (editable install) it is the repository's ``urdf/`` folder.
    """
    candidates = (
        _PACKAGE_DIR / "data" / "planar_hopper.urdf",
        _PACKAGE_DIR.parent / "urdf" / "planar_hopper.urdf",
    )
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    from pinhop.errors import ModelError

    raise ModelError(
        "planar_hopper.urdf not found; looked in " + ", ".join(str(c) for c in candidates)
    )
