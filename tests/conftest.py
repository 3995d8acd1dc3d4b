"""Fixtures shared by the whole test suite."""

from __future__ import annotations

from pathlib import Path

import pytest
from native_support import require_native

REPO_ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The source checkout's top-level directory (holds pyproject.toml and urdf/)."""
    return REPO_ROOT


@pytest.fixture
def native_or_skip(request: pytest.FixtureRequest) -> None:
    """For tests parametrized by ``backend``: require the native library where it is used."""
    callspec = getattr(request.node, "callspec", None)
    if callspec is None or callspec.params.get("backend", "native") == "native":
        require_native()
