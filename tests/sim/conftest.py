"""Fixtures of the simulator tests."""

from __future__ import annotations

import pytest

from pinhop.model.robot import Robot, load_robot


@pytest.fixture(scope="module")
def robot() -> Robot:
    return load_robot()
