"""The planner and the controller refuse infeasible hops, with a typed error with fields."""

from __future__ import annotations

import dataclasses

import pytest

from pinhop.cli import main
from pinhop.control.hopping import ControllerSettings, HoppingController
from pinhop.experiments.paper import PAPER_HOP
from pinhop.feasibility import ConstraintViolationError
from pinhop.planning.flight import HopObjective

FAST = dataclasses.replace(PAPER_HOP, objective=HopObjective(2.5, 0.4, 0.0))


def test_pinhop_plan_refuses_an_infeasible_hop_in_one_line(capsys):
    assert main(["plan", "--velocity", "1e9"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "violates" in err and "--allow-infeasible" in err
    assert main(["plan", "--velocity", "1e9", "--allow-infeasible", "--json"]) == 0
    assert main(["plan"]) == 0  # section 4.1


def test_the_controller_refuses_and_names_the_constraint(robot):
    with pytest.raises(ConstraintViolationError) as info:
        HoppingController(robot, [PAPER_HOP, FAST])
    error = info.value
    assert error.hop_index == 1 and error.margin < 0
    assert error.constraint in error.evaluation.violations
    assert error.phase in ("stance", "flight", "impact")
    assert f"hop 1 violates {error.constraint}" in str(error)
    # an expert flies it anyway
    HoppingController(robot, [PAPER_HOP, FAST], ControllerSettings(allow_infeasible=True))


def test_the_paper_experiments_pass_the_guard(robot):
    from pinhop.experiments.paper import steady_state_config, transition_config

    for config in (steady_state_config(4), transition_config(4)):
        HoppingController(robot, list(config.hops), config.controller)
