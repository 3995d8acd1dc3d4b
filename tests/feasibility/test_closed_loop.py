"""Sampled entries in the closed-loop simulator: feasible ones hop as planned, infeasible not.

Tolerances (those of tests/experiments/test_paper.py for section 4.1): over the last three of
six hops, step length within 5 mm of lambda, flight velocity within 1 % of nu, body angle at
touch-down within 0.5 deg of the planned one. Measured on the three feasible samples below:
0.1 mm, 0.16 %, 0.2 deg. The infeasible samples bind on the ZMP (the heel or the toe): the
controller's ankle truncation keeps the ZMP in the foot, so the robot cannot follow the
plan: it falls, or misses the velocity or the body angle by more than those tolerances
(measured 3-20 %, 1-7 deg), with the ZMP held at the truncation's edge (the constraint the
table said binds).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinhop.control.hopping import ControllerSettings
from pinhop.experiments.paper import ExperimentConfig, run_experiment
from pinhop.feasibility.sweep import SweepSpec
from pinhop.model.coordinates import Shape
from pinhop.planning.flight import HopObjective
from pinhop.planning.sequence import HopSpec

SAMPLE = SweepSpec.from_dict({
    "mode": "random", "samples": 200, "seed": 12, "chunk_size": 200,
    "axes": {
        "velocity": {"range": [0.8, 1.4]},
        "step_length": {"range": [0.3, 0.55]},
        "touchdown_theta3": {"range": [74, 86], "unit": "deg"},
        "takeoff_theta12": {"range": [36, 48], "unit": "deg"},
        "touchdown_theta23": {"range": [-48, -36], "unit": "deg"},
    },
})
HOPS = 6


@pytest.fixture(scope="module")
def sampled(evaluator):
    cols = SAMPLE.chunk_columns(0)
    cols.pop("index")
    return evaluator.evaluate_columns(cols)


def _spec(out, i):
    return HopSpec(
        HopObjective(out["velocity"][i], out["step_length"][i], out["step_height"][i]),
        Shape(out["takeoff_theta12"][i], out["takeoff_theta23"][i], out["takeoff_theta3"][i]),
        Shape(out["touchdown_theta12"][i], out["touchdown_theta23"][i],
              out["touchdown_theta3"][i]),
    )


def _run(robot, spec):
    config = ExperimentConfig(
        "sample", (spec,) * HOPS, controller=ControllerSettings(allow_infeasible=True)
    )
    return run_experiment(config, robot, progress=False)


def _errors(result):
    hops = result.hops[-3:]
    return (
        max(abs(h.step_length - h.step_length_planned) for h in hops),
        max(abs(h.flight_velocity / h.flight_velocity_planned - 1.0) for h in hops),
        max(abs(math.degrees(h.theta3_touchdown - h.theta3_touchdown_planned)) for h in hops),
    )


def test_sampled_feasible_entries_hop_as_planned(robot, sampled):
    feasible = np.flatnonzero(sampled["feasible"])[:3]
    assert feasible.size == 3
    for i in feasible:
        result = _run(robot, _spec(sampled, i))
        assert result.ok, (i, result.simulation.failure)
        step, velocity, theta3 = _errors(result)
        assert step < 5e-3 and velocity < 0.01 and theta3 < 0.5, (i, step, velocity, theta3)


def test_sampled_infeasible_entries_do_not(robot, sampled):
    zmp = np.flatnonzero(
        (sampled["status"] == "infeasible") & np.isin(sampled["binding"], ["zmp_heel", "zmp_toe"])
    )[:2]
    assert zmp.size == 2
    l_f2 = robot.params.heel_length
    window = ControllerSettings().zmp_margin
    for i in zmp:
        result = _run(robot, _spec(sampled, i))
        if not result.ok:
            continue  # it fell, tipped or slipped
        step, velocity, theta3 = _errors(result)
        assert step > 5e-3 or velocity > 0.01 or theta3 > 0.5, (i, step, velocity, theta3)
        # the binding constraint seen in the log: the ZMP sat on the truncation's edge
        if sampled["binding"][i] == "zmp_heel":
            assert min(h.zmp_min for h in result.hops[:-1]) == pytest.approx(
                -window * l_f2, abs=1e-4
            )
