"""Atomic file output for every pinhop writer (and viz): a temporary file, then a rename.

Every temporary file pinhop creates is named ``.pinhop-tmp-<pid>-<random>-<name>``
(:data:`TMP_PREFIX`, :func:`temporary_name`) in the destination folder: a handled error or
signal removes it at once, and :func:`remove_leftovers` removes those of a process that no
longer runs (a hard kill, a power cut) the next time pinhop writes into the folder.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: Name prefix of every temporary file pinhop writes.
TMP_PREFIX = ".pinhop-tmp-"


def temporary_name(name: str) -> str:
    """A fresh temporary file name for ``name`` (this process's id and a random token)."""
    return f"{TMP_PREFIX}{os.getpid()}-{secrets.token_hex(4)}-{name}"


def _owner(path: Path) -> int | None:
    """The process id in a temporary file's name, None if it has none."""
    head = path.name[len(TMP_PREFIX):].split("-", 1)[0]
    return int(head) if head.isdigit() else None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_leftovers(folder: str | os.PathLike[str], *, own: bool = False) -> list[Path]:
    """Remove pinhop's temporary files in ``folder`` (and its ``figures/``) of dead processes.

    Args:
        folder: The output folder.
        own: Also remove this process's own temporary files (at the end of a run).

    Returns:
        The files removed.
    """
    removed = []
    base = Path(folder)
    for directory in (base, base / "figures"):
        if not directory.is_dir():
            continue
        for path in directory.glob(TMP_PREFIX + "*"):
            pid = _owner(path)
            mine = pid == os.getpid()
            if (mine and own) or (not mine and (pid is None or not _alive(pid))):
                with contextlib.suppress(OSError):
                    path.unlink()
                    removed.append(path)
    return removed


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], mode: int = 0o644) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    The temporary file lives in the destination folder (so ``os.replace`` is a rename on one
    file system, atomic on POSIX); a reader never sees a half-written file, and on any
    exception (a signal's included) the temporary file is removed and ``path`` is left as it
    was.

    Args:
        path: Destination file. Its folder is created if missing.
        mode: Permissions of the file written.

    Yields:
        The temporary path to write to (named as :func:`temporary_name`, not yet created).
    """
    target = Path(path)
    tmp = target.parent / temporary_name(target.name)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        yield tmp
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_json_atomic(path: str | os.PathLike[str], data: object) -> Path:
    """Write ``data`` as indented JSON (NaN refused) to ``path`` atomically."""
    return write_text_atomic(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def write_npz_atomic(path: str | os.PathLike[str], arrays: Mapping[str, Any]) -> Path:
    """Write ``arrays`` as a compressed npz file to ``path`` atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as stream:
        np.savez_compressed(stream, **arrays)
    return Path(path)
