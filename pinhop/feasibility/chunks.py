"""The chunk store: each finished chunk saved as its own Parquet file, so a sweep resumes.

The chunks of ``<out>`` live in ``<out>.chunks/`` (``chunk-0000012.parquet``, with the
sweep's digest and settings in ``sweep.json``) until the table is joined; an interrupted
sweep leaves them, and the same sweep run again evaluates only the missing ones.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

from pinhop.errors import ConfigurationError
from pinhop.feasibility.table import read_arrow, to_arrow, write_parquet


def chunk_folder(out: str | os.PathLike[str]) -> Path:
    """The folder holding a sweep's finished chunks until its table is written."""
    out = Path(out)
    return out.with_name(out.name + ".chunks")


def _chunk_path(folder: Path, chunk: int) -> Path:
    return folder / f"chunk-{chunk:07d}.parquet"


def open_store(folder: Path, digest: str, settings: dict) -> bool:
    """Create the chunk folder of a sweep, or check that an existing one is this sweep's.

    Args:
        folder: The chunk folder.
        digest: :meth:`SweepSpec.digest` of the sweep.
        settings: :meth:`SweepSpec.to_dict`, kept with the digest.

    Returns:
        Whether the folder was created now.

    Raises:
        ConfigurationError: The folder holds the chunks of another sweep.
    """
    manifest = folder / "sweep.json"
    if folder.exists():
        try:
            found = json.loads(manifest.read_text()).get("digest")
        except (OSError, ValueError):
            found = None
        if found != digest:
            raise ConfigurationError(
                f"{folder} holds the chunks of another sweep; delete it or choose another --out"
            )
        return False
    folder.mkdir(parents=True)
    from pinhop.atomic import write_json_atomic

    write_json_atomic(manifest, {"digest": digest, "sweep": settings})
    return True


def finished_chunks(folder: Path, total: int) -> set[int]:
    """The chunks of ``0..total - 1`` saved in ``folder``."""
    return {c for c in range(total) if _chunk_path(folder, c).is_file()}


def save_chunk(folder: Path, chunk: int, columns: dict) -> None:
    """Save one chunk's columns (atomically)."""
    write_parquet(_chunk_path(folder, chunk), to_arrow(columns))


def join_chunks(folder: Path, total: int) -> Any:
    """All chunks of the folder, in order, as one Arrow table."""
    import pyarrow as pa

    parts = [read_arrow(_chunk_path(folder, c)) for c in range(total)]
    return pa.concat_tables(parts)


def remove_store(folder: Path, ignore_errors: bool = False) -> None:
    """Remove the chunk folder (its table is written, or nothing in it is worth a resume)."""
    shutil.rmtree(folder, ignore_errors=ignore_errors)


__all__ = ["chunk_folder", "finished_chunks", "join_chunks", "open_store", "remove_store",
           "save_chunk"]
