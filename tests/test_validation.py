"""Public constructors refuse wrong types and non-finite numbers with ConfigurationError.

One line naming the class, the field and the value, instead of a TypeError or
AttributeError far away (or, for a NaN threshold, a check silently switched off).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinhop.control.hopping import ControllerSettings, TrackingGains
from pinhop.control.interface import SinkageCompensation
from pinhop.errors import ConfigurationError
from pinhop.experiments.paper import PAPER_HOP, ExperimentConfig, run_experiment
from pinhop.experiments.streaming import HopMeter, StreamingNpzWriter
from pinhop.model.coordinates import Shape
from pinhop.model.robot import LinkParameters, load_robot
from pinhop.planning.flight import Clearance, FlightSettings, FootMotion, HopObjective, KickFactors
from pinhop.planning.sequence import HopSpec
from pinhop.sim.ground import GroundParameters
from pinhop.sim.log import LogRecorder
from pinhop.sim.simulator import FailureCriteria, Simulator
from pinhop.sim.terrain import FlatTerrain, StepTerrain
from pinhop.validation import check_fields, finite

CASES = {
    "ground stiffness str": (lambda: GroundParameters(stiffness="abc"), "stiffness"),
    "ground friction nan": (lambda: GroundParameters(friction=math.nan), "friction"),
    "criteria nan": (lambda: FailureCriteria(min_cog_height=math.nan), "min_cog_height"),
    "criteria str": (lambda: FailureCriteria(max_slip="2mm"), "max_slip"),
    "settings gains None": (lambda: ControllerSettings(gains=None), "gains"),
    "settings flight str": (lambda: ControllerSettings(flight_settings="x"), "flight_settings"),
    "gains str": (lambda: TrackingGains(flight_kp="a"), "flight_kp"),
    "objective str": (lambda: HopObjective("1", 0.4, 0.0), "velocity"),
    "objective inf": (lambda: HopObjective(1.0, math.inf, 0.0), "step_length"),
    "clearance str": (lambda: Clearance("x"), "foot_height"),
    "flight settings str": (lambda: FlightSettings(tolerance="x"), "tolerance"),
    "foot motion str": (lambda: FootMotion("a", 0, 0, 0), "xdot"),
    "kick None": (lambda: KickFactors(None), "k1"),
    "hop spec None": (lambda: HopSpec(objective=None, takeoff=None, touchdown=None),
                      "objective"),
    "hop spec motion": (lambda: HopSpec(PAPER_HOP.objective, PAPER_HOP.takeoff,
                                        PAPER_HOP.touchdown, foot_motion=(1, 0)), "foot_motion"),
    "shape str": (lambda: Shape("a", 0.0, 0.0), "theta12"),
    "shape bool": (lambda: Shape(True, 0.0, 0.0), "theta12"),
    "link mass str": (lambda: LinkParameters("x", 0.3, "heavy", 0.01, 0.5), "mass"),
    "flat str": (lambda: FlatTerrain("a"), "level"),
    "step str": (lambda: StepTerrain(["a"], [0.0, 0.1]), "StepTerrain"),
    "experiment controller None": (
        lambda: ExperimentConfig("x", (PAPER_HOP,), controller=None), "controller"),
    "experiment ground str": (
        lambda: ExperimentConfig("x", (PAPER_HOP,), ground="soft"), "ground"),
    "experiment terrain int": (
        lambda: ExperimentConfig("x", (PAPER_HOP,), terrain=3), "terrain"),
    "experiment dt bool": (
        lambda: ExperimentConfig("x", (PAPER_HOP,), dt_flight=True), "dt_flight"),
    "experiment dt nan": (
        lambda: ExperimentConfig("x", (PAPER_HOP,), dt_stance=math.nan), "dt_stance"),
    "experiment hops str": (lambda: ExperimentConfig("x", "hops"), "hops"),
    "simulator dt str": (lambda: Simulator(load_robot(), dt_flight="a"), "dt_flight"),
    "simulator robot None": (lambda: Simulator(None), "robot"),
    "simulator ground str": (lambda: Simulator(load_robot(), ground="x"), "ground"),
    "run interrupt": (
        lambda: run_experiment(ExperimentConfig("x", (PAPER_HOP,)), interrupt=3), "interrupt"),
    "writer path": (lambda: StreamingNpzWriter(3), "path"),
    "meter weight": (lambda: HopMeter([], "heavy", 0.2, 0.01), "weight"),
    "recorder capacity": (lambda: LogRecorder("big"), "capacity"),
    "recorder chunk": (lambda: LogRecorder(chunk_rows="many", sink=print), "chunk_rows"),
    "recorder sink": (lambda: LogRecorder(sink="disk"), "sink"),
    "sinkage str": (lambda: SinkageCompensation((0.0, 0.0), "a", 0.1), "lever_a"),
    "run memory rows": (
        lambda: run_experiment(ExperimentConfig("x", (PAPER_HOP,)), memory_rows=-1),
        "memory_rows"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_wrong_types_and_non_finite_values_are_refused_in_one_line(name):
    build, field = CASES[name]
    with pytest.raises(ConfigurationError) as info:
        build()
    message = str(info.value)
    assert field in message and "\n" not in message, message


def test_good_values_pass_and_a_list_of_hops_is_a_tuple():
    config = ExperimentConfig("x", [PAPER_HOP, PAPER_HOP])
    assert config.hops == (PAPER_HOP, PAPER_HOP)
    assert GroundParameters(stiffness=np.float64(2e6)).stiffness == 2e6  # numpy numbers too
    assert FailureCriteria(max_slip=None).max_slip is None


def test_finite_bounds():
    assert finite("x", 2, low=1, high=3) == 2.0
    for value, kwargs in ((0.0, {"low": 0.0, "low_open": True}), (4, {"high": 3}),
                          (1.5, {"integer": True}), ("1", {}), (math.nan, {})):
        with pytest.raises(ConfigurationError):
            finite("x", value, **kwargs)


def test_check_fields_ignores_other_annotations():
    from dataclasses import dataclass

    @dataclass
    class Free:
        values: list[float]
        label: str = "a"

    check_fields(Free([1.0, "not checked here"]))
    with pytest.raises(ConfigurationError, match="label"):
        check_fields(Free([], label=3))
