"""Optional extras in the tests: skipped where not installed, a failure under CI.

CI installs every extra (``make install``), so a missing one there is an install bug to
report, not a test to skip (the same rule as the browser and the native backend).
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

import pytest


def require(module: str, extra: str) -> ModuleType:
    """Import ``module`` of the optional ``extra``; without it, fail under CI, else skip."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        message = f"{module} is not installed ({exc}); pip install -e '.[{extra}]'"
        if os.environ.get("CI"):
            pytest.fail(message + "; CI must install the extra (make install does)")
        pytest.skip(message, allow_module_level=True)
