"""pinhop's compiled kernels (``_kernels``): pure C twins of hot numerical functions.

Built from ``pinhop/native/src/*.cpp`` by :mod:`pinhop.native.build` (``pip install`` runs
it; ``python -m pinhop.native.build`` rebuilds in a checkout). Every kernel is the compiled
twin of a Python function that stays in the package as the reference (the tests compare the
two) and as the fallback: :func:`kernels` returns the library, or ``None`` when it is not
built, is stale (built from other sources than the checkout's), speaks another ABI, or the
environment says ``PINHOP_KERNELS=0`` (what benches and tests use to time or check the
Python path); callers then run their Python code. :func:`unavailable_reason` says why.

This package sits below every layer of pinhop (it imports nothing of pinhop), so the model,
the planners and the controller may all use it.
"""

from __future__ import annotations

import ctypes
import functools
import os

from pinhop.native.build import KERNELS

__all__ = ["ABI_VERSION", "kernels", "unavailable_reason", "use_kernels"]

#: The kernels' ABI this package speaks (``PK_ABI_VERSION`` in ``src/pk.h``).
ABI_VERSION = 1
#: Environment switch: ``PINHOP_KERNELS=0`` runs the Python references instead.
ENVIRONMENT = "PINHOP_KERNELS"


@functools.cache
def _load() -> ctypes.CDLL | str:
    path = KERNELS.path
    if not path.is_file():
        return (f"the kernels library {path.name} was not built (`python -m "
                "pinhop.native.build` builds it in a source checkout)")
    try:
        lib = ctypes.CDLL(str(path))
        lib.pk_abi_version.restype = ctypes.c_int
        lib.pk_source_hash.restype = ctypes.c_char_p
        version = lib.pk_abi_version()
        built = lib.pk_source_hash().decode()
    except (OSError, AttributeError) as exc:
        return f"the kernels library {path} does not load: {exc}"
    if version != ABI_VERSION:
        return f"the kernels library {path} has ABI {version}, expected {ABI_VERSION}"
    if KERNELS.has_sources() and built != KERNELS.source_hash():
        return (f"the kernels library {path.name} is stale (built from source {built}, the "
                f"source is now {KERNELS.source_hash()}): run `python -m pinhop.native.build`")
    return lib


def unavailable_reason() -> str | None:
    """Why :func:`kernels` returns ``None``, or ``None`` when it returns the library."""
    if os.environ.get(ENVIRONMENT, "") == "0":
        return f"{ENVIRONMENT}=0 asks for the Python references"
    lib = _load()
    return lib if isinstance(lib, str) else None


def kernels() -> ctypes.CDLL | None:
    """The compiled kernels, or ``None`` (callers then run their Python reference).

    ``PINHOP_KERNELS=0`` in the environment, read at each call, forces ``None``.
    """
    if os.environ.get(ENVIRONMENT, "") == "0":
        return None
    lib = _load()
    return None if isinstance(lib, str) else lib


def use_kernels() -> bool:
    """True when :func:`kernels` returns the library."""
    return kernels() is not None
