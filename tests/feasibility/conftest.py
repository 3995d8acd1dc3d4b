"""Fixtures of the feasibility tests."""

from __future__ import annotations

import pytest

from pinhop.feasibility import Evaluator
from pinhop.model.robot import load_robot


@pytest.fixture(scope="session")
def robot():
    return load_robot()


@pytest.fixture(scope="session")
def evaluator(robot):
    return Evaluator(robot)
