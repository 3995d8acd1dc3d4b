"""What the controller does not know: a perturbed robot, sensors, scenarios and their parsing."""

from __future__ import annotations

import argparse
import math

import numpy as np
import pinocchio as pin
import pytest

from pinhop.control.hopping import HoppingController
from pinhop.control.interface import ContactInfo, Observation
from pinhop.errors import ConfigurationError
from pinhop.experiments.paper import PAPER_HOP, steady_state_config
from pinhop.experiments.scenario import (
    Scenario,
    TerrainSurprise,
    add_arguments,
    load_scenario,
    parse_mismatch,
    parse_noise,
    parse_push,
    run_scenario,
    scenario_from_args,
)
from pinhop.model.robot import load_robot
from pinhop.sim.mismatch import RobotMismatch, perturbed_robot
from pinhop.sim.sensors import SensorModel, _Sensors, with_sensors


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def test_a_perturbed_robot_is_a_copy_with_the_changes(robot):
    before = pin.computeTotalMass(robot.model)
    mismatch = RobotMismatch(mass_scale=(0.9, 1.1, 1.2), com_offset=((0, 0), (0, 0), (0.01, -0.01)),
                             length_scale=(1.05, 1.0), effort_scale=(0.5, 1.0))
    real = perturbed_robot(robot, mismatch)
    assert pin.computeTotalMass(robot.model) == before  # the nominal model is untouched
    masses = [real.model.inertias[j].mass / robot.model.inertias[j].mass for j in (1, 2, 3)]
    np.testing.assert_allclose(masses, (0.9, 1.1, 1.2), rtol=1e-14)
    np.testing.assert_allclose(
        real.model.inertias[3].lever[:2] - robot.model.inertias[3].lever[:2], (0.01, -0.01),
        atol=1e-15)
    assert real.model.jointPlacements[2].translation[0] == pytest.approx(
        1.05 * robot.model.jointPlacements[2].translation[0], rel=1e-14)
    assert real.params.lower_leg.length == pytest.approx(1.05 * robot.params.lower_leg.length)
    assert real.model.effortLimit[3] == pytest.approx(0.5 * robot.model.effortLimit[3])
    assert perturbed_robot(robot, RobotMismatch()) is robot


@pytest.mark.parametrize("kwargs", [
    {"mass_scale": (1.0, 1.0)}, {"mass_scale": (1.0, 1.0, 0.0)},
    {"com_offset": ((0, 0), (0, 0), (0.5, 0))}, {"length_scale": (1.0, math.nan)},
])
def test_bad_mismatches_are_refused(kwargs):
    with pytest.raises(ConfigurationError):
        RobotMismatch(**kwargs)


def _observation(t=0.0, contact=False):
    q = np.array([0.1, 0.0, math.cos(1.2), math.sin(1.2), 0.5, -0.3])
    v = np.array([0.5, -0.2, 0.1, 0.2, 0.3])
    return Observation(t, q, v, ContactInfo(contact, q[:2].copy(), np.zeros(2)))


def test_sensor_noise_has_the_stated_deviation_and_bias_and_is_seeded():
    model = SensorModel(angle_noise=5e-3, rate_noise=5e-2, foot_noise=2e-3,
                        angle_bias=(1e-3, 0.0, 0.0), seed=7)
    line = _Sensors(model)
    obs = _observation()
    samples = [line.measure(obs) for _ in range(4000)]
    theta1 = np.array([math.atan2(s.q[3], s.q[2]) for s in samples]) - 1.2
    knee = np.array([s.q[4] for s in samples]) - 0.5
    rate = np.array([s.v[3] for s in samples]) - 0.2
    foot = np.array([s.contact.foot[0] for s in samples]) - 0.1
    # 4000 samples: the deviation within 5 %, the mean within 4 standard errors
    for values, sigma, bias in ((theta1, 5e-3, 1e-3), (knee, 5e-3, 0.0), (rate, 5e-2, 0.0),
                                (foot, 2e-3, 0.0)):
        assert np.std(values) == pytest.approx(sigma, rel=0.05)
        assert abs(np.mean(values) - bias) < 4 * sigma / math.sqrt(4000)
    again = _Sensors(model).measure(obs)
    np.testing.assert_array_equal(again.q, samples[0].q)


def test_a_delayed_sampled_sensor_hands_over_old_samples_on_the_current_clock():
    line = _Sensors(SensorModel(delay=2e-3, sample_period=1e-3))
    line.reset(0.0)
    seen = [line.observe(_observation(t, contact=t >= 4.5e-3)) for t in
            np.arange(0.0, 10e-3, 0.25e-3)]
    # each answer has the current time; the contact (from 4.5 ms) is seen from the sample
    # at 5 ms, delivered at 7 ms
    assert [o.time for o in seen] == pytest.approx(list(np.arange(0.0, 10e-3, 0.25e-3)))
    first = next(o.time for o in seen if o.contact.in_contact)
    assert first == pytest.approx(7e-3)
    assert line.next_call() == pytest.approx(10e-3)


def test_the_controller_sees_the_touchdown_late_by_the_delay_and_sampling(robot):
    config = steady_state_config(3)
    plain = run_scenario(Scenario("plain", config), robot)
    sensed = run_scenario(Scenario("late", config, sensors=SensorModel(
        delay=2e-3, sample_period=1e-3)), robot)
    assert plain.completed and sensed.completed
    for a, b in zip(plain.experiment.records[:1], sensed.experiment.records[:1], strict=True):
        late = b.touchdown_time - sensed.experiment.hops[a.index].touchdown_time
        assert 2e-3 - 1e-9 <= late <= 3e-3 + 1e-9
    # the wrapper passes the controller's attributes through
    controller = with_sensors(HoppingController(robot, [PAPER_HOP]), SensorModel())
    assert controller.records == [] and callable(controller.schedule)


def test_bad_sensor_models_are_refused():
    for kwargs in ({"angle_noise": -1.0}, {"delay": 1e-3}, {"sample_period": 0.0},
                   {"foot_bias": (1.0,)}, {"seed": 1.5}):
        with pytest.raises(ConfigurationError):
            SensorModel(**kwargs)


def test_a_heavier_simulated_body_changes_the_run_and_the_controller_keeps_its_model(robot):
    config = steady_state_config(4)
    plain = run_scenario(Scenario("plain", config), robot)
    heavy = run_scenario(Scenario("heavy", config, mismatch=RobotMismatch.body(mass=1.1)), robot)
    assert heavy.experiment.robot is not robot
    assert pin.computeTotalMass(heavy.experiment.robot.model) > pin.computeTotalMass(robot.model)
    # the heavier body lands a few millimetres off where the nominal one does
    assert abs(heavy.experiment.hops[0].step_length - plain.experiment.hops[0].step_length) > 1e-3


def test_a_surprise_terrain_places_its_risers_midway_ahead_of_the_footholds():
    surprise = TerrainSurprise(height=0.02, every=3, first=2, seed=1)
    assert surprise.hops(12) == [2, 5, 8, 11]
    terrain = surprise.terrain()
    for hop in range(12):
        terrain.touchdown(hop, 0.4 * (hop + 1) + 0.001 * hop)  # drifting footholds
    assert terrain.edges == pytest.approx([0.4 * k + 0.001 * (k - 1) + 0.2 for k in (2, 5, 8, 11)])
    steps = np.diff(terrain.levels)
    assert np.all(np.abs(np.abs(steps) - 0.02) < 1e-15)
    assert terrain.height(terrain.edges[0] - 1e-9) == 0.0
    assert terrain.height(terrain.edges[0]) == terrain.levels[1]


def test_a_surprise_run_completes_and_meets_each_step_midway(robot):
    result = run_scenario(Scenario.steady("s", 8, surprise=TerrainSurprise(first=3, every=3)),
                          robot)
    assert result.completed and result.disturbed == (3, 6)
    feet = [h.touchdown_time for h in result.experiment.hops]
    assert len(feet) == 8
    heights = [h.step_height for h in result.experiment.hops]
    assert abs(abs(heights[3]) - 0.02) < 2e-3 and abs(abs(heights[6]) - 0.02) < 2e-3


def test_push_noise_and_mismatch_flags_parse():
    push = parse_push("6,0@flight:10:0.5")
    assert push.impulse == (6.0, 0.0) and push.phase == "flight" and push.hop == 10
    assert push.force_vector == pytest.approx((600.0, 0.0))
    timed = parse_push("-3,1@1.25/0.02#upper_leg")
    assert timed.time == 1.25 and timed.duration == 0.02 and timed.body == "upper_leg"
    noise = parse_noise("angle=5e-3;rate=5e-2;foot=2e-3;delay=2e-3;period=1e-3;seed=3")
    assert noise == SensorModel(5e-3, 5e-2, 2e-3, delay=2e-3, sample_period=1e-3, seed=3)
    mismatch = parse_mismatch("body_mass=1.2;link_mass=0.9;body_com=0.01")
    assert mismatch.mass_scale == pytest.approx((0.9, 0.9, 1.08))
    assert mismatch.com_offset[2] == (0.01, 0.0)
    for bad in ("6,0", "6@1", "6,0@air:1:0.5", "6,0@flight:x:0.5", "a,b@1"):
        with pytest.raises(ConfigurationError):
            parse_push(bad)
    with pytest.raises(ConfigurationError, match="unknown key"):
        parse_noise("angel=1")
    with pytest.raises(ConfigurationError, match="unknown key"):
        parse_mismatch("mass=1")


def test_a_toml_scenario_file_and_the_flags_add_up(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(
        'name = "file"\nhops = 7\n[ground]\nstiffness = 3e4\nfriction = 0.5\n'
        '[[push]]\nimpulse = [2.0, 0.0]\nphase = "flight"\nhop = 3\nfraction = 0.5\n'
        '[mismatch]\nmass_scale = [1.0, 1.0, 1.1]\n'
        '[surprise]\nheight = 0.01\nevery = 2\n', encoding="utf-8")
    scenario = load_scenario(path)
    assert scenario.name == "file" and len(scenario.experiment.hops) == 7
    assert scenario.experiment.ground.stiffness == 3e4
    assert scenario.experiment.ground.tangential_stiffness == 3e4
    assert scenario.pushes[0].hop == 3 and scenario.mismatch.mass_scale[2] == 1.1
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(["--scenario", str(path), "--push=-1,0@stance:4:0.5",
                              "--noise", "angle=1e-3"])
    combined = scenario_from_args(args, steady_state_config(2))
    assert len(combined.pushes) == 2 and combined.sensors.angle_noise == 1e-3
    assert scenario_from_args(parser.parse_args([]), steady_state_config(2)) is None
    path.write_text("name = 'x'\n[sensors]\nangle = 1\n", encoding="utf-8")
    with pytest.raises(ConfigurationError, match="unknown keys"):
        load_scenario(path)
    path.write_text("name = \n", encoding="utf-8")
    with pytest.raises(ConfigurationError, match="not valid TOML"):
        load_scenario(path)


def test_pinhop_run_takes_the_flags(tmp_path, capsys):
    from pinhop.cli import main

    code = main(["run", "steady", "--hops", "3", "--out", str(tmp_path), "--no-viz", "--quiet",
                 "--json", "--push", "2,0@flight:1:0.5", "--mismatch", "body_mass=1.05"])
    assert code == 0
    import json

    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["completed"] and len(summary["hops"]) == 3
    code = main(["run", "steady", "--out", str(tmp_path), "--push", "2@1"])
    assert code == 2
    assert "--push" in capsys.readouterr().err
