"""TEMPORARY (helper K1, until main's "native: one build for several libraries" lands).

``kernels()`` loads a hand-compiled ``_kernels`` library from ``PINHOP_KERNELS`` or returns
None. Replaced by main's version at the merge.
"""

from __future__ import annotations

import ctypes
import os
from functools import lru_cache


@lru_cache(maxsize=1)
def kernels() -> ctypes.CDLL | None:
    """The compiled kernels library, or None when it is not built."""
    path = os.environ.get("PINHOP_KERNELS")
    if not path or not os.path.exists(path):
        return None
    return ctypes.CDLL(path)
