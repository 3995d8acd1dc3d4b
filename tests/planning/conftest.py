"""Fixtures shared by the planning tests."""

from __future__ import annotations

import pytest

from pinhop.model.robot import Robot, load_robot


@pytest.fixture(scope="session")
def robot() -> Robot:
    """The planar hopper shipped with pinhop (frozen; no planning test modifies it)."""
    return load_robot()
