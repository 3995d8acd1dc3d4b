import math

import numpy as np
import pytest
from simhelpers import (
    ConstantController,
    posture_controller,
    riser_approach,
    standing_configuration,
    tilted_robot,
    unlimited_drives,
)

from pinhop.control.interface import JointCommand, joint_positions
from pinhop.errors import ConfigurationError, SimulationError
from pinhop.sim.ground import GroundParameters
from pinhop.sim.log import TAKEOFF, TOUCHDOWN
from pinhop.sim.simulator import FailureCriteria, Simulator
from pinhop.sim.terrain import StepTerrain


def _settled(log, after):
    return log.t >= after


def test_standing_robot_carries_its_weight_with_the_zmp_under_the_cog(robot):
    q0 = standing_configuration(robot, cog_ahead=0.03)
    result = Simulator(robot).run(posture_controller(robot, q0), q0, np.zeros(5), 3.0)
    assert result.ok, result.failure
    log = result.log
    last = -1
    weight = robot.params.total_mass * robot.params.gravity
    # at rest the ground carries M g exactly: the slowest closed-loop mode (the robot
    # swaying on its ankle PD) decays by e every 0.13 s, to ~1e-10 N after 3 s
    np.testing.assert_allclose(log.grf[last], [0.0, weight], rtol=1e-9, atol=1e-7)
    # moment balance of the massless foot: tau_A / R_y = X_G - X_F (ERRATA, eqs. 29-30)
    np.testing.assert_allclose(
        log.zmp[last],
        log.com[last, 0] - log.foot[last, 0],
        atol=1e-9,
        err_msg="ZMP vs COG projection",
    )
    np.testing.assert_allclose(log.tau[last, 2], weight * log.zmp[last], rtol=1e-9)
    # static sinkage M g / k, with no event: the robot started on the ground and stayed
    np.testing.assert_allclose(-log.foot[last, 1], weight / GroundParameters().stiffness, rtol=1e-9)
    assert log.phase.all() and not result.events


def test_ballistic_drop_lands_at_the_analytic_time_without_blowing_up(robot):
    height = 0.1
    q0 = standing_configuration(robot, height=height)
    result = Simulator(robot).run(posture_controller(robot, q0), q0, np.zeros(5), 1.0)
    assert result.ok, result.failure
    touchdowns = result.log.event_times(TOUCHDOWN)
    # the rigid posture falls exactly on the parabola (the scheme is exact for constant
    # accelerations and the flight projection keeps the COG on it): event to 1e-9 s
    np.testing.assert_allclose(
        touchdowns[0], math.sqrt(2 * height / robot.params.gravity), atol=1e-9
    )
    # one contact, no chatter: micro-rebounds stay inside the stance (lift-off clearance)
    assert [e.kind for e in result.events] == [TOUCHDOWN]
    foot_y = result.log.foot[:, 1]
    # landing at 1.4 m/s: the foot sinks about 2 mm (no penetration blow-up), then settles
    assert -foot_y.min() < 5e-3
    weight = robot.params.total_mass * robot.params.gravity
    np.testing.assert_allclose(-foot_y[-1], weight / GroundParameters().stiffness, rtol=1e-3)


def test_halving_the_step_changes_a_drop_little(robot):
    q0 = standing_configuration(robot, height=0.05)
    v0 = np.array([0.0, 0.0, 0.5, -1.0, 0.5])  # joints moving at release
    finals = []
    for dt in (1e-3, 5e-4):
        sim = Simulator(robot, dt_flight=dt, dt_stance=dt / 2)
        log = sim.run(posture_controller(robot, q0), q0, v0, 0.6).log
        finals.append(np.r_[log.foot[-1], log.com[-1]])
    # foot and COG after landing and settling move by less than 0.2 mm (measured 0.09 mm;
    # 0.07 mm between 5e-4 and 2.5e-4 s: the landing impact converges slowly)
    np.testing.assert_allclose(finals[0], finals[1], atol=2e-4)


def test_stick_holds_without_creep_below_the_friction_cap():
    robot = tilted_robot(0.1)  # tangential load 0.1 M g < mu f_n = 0.8 M g
    q0 = standing_configuration(robot, cog_ahead=0.0)
    result = Simulator(robot).run(posture_controller(robot, q0), q0, np.zeros(5), 4.0)
    assert result.ok, result.failure
    log = result.log
    settled = log.t >= 2.5
    x = log.foot[settled, 0]
    # elastic deflection F_t / k_t ~ 11 N / 1e6 N/m = 11 um, then no creep: the foot stays
    # within 1e-9 m over the last 1.5 s (a tanh or viscous law creeps mm per stance)
    assert np.ptp(x) < 1e-9, np.ptp(x)
    # the stick spring carries the whole tangential load: R_x / R_y = tan(tilt)
    ratio = np.abs(log.grf[settled, 0] / log.grf[settled, 1])
    np.testing.assert_allclose(ratio, math.tan(0.1), rtol=1e-6)


def test_slides_above_the_friction_cap_and_reports_it():
    robot = tilted_robot(0.1)  # tangential load 0.1 M g > mu f_n = 0.05 M g
    q0 = standing_configuration(robot, cog_ahead=0.0)
    ground = GroundParameters(friction=0.05)
    free = Simulator(robot, ground=ground, failure=FailureCriteria(max_slip=None))
    log = free.run(posture_controller(robot, q0), q0, np.zeros(5), 0.5).log
    # the foot slides and the friction force stays at its cap mu f_n
    assert log.foot[-1, 0] - log.foot[0, 0] > 0.05
    late = log.t > 0.2
    np.testing.assert_allclose(
        np.abs(log.grf[late, 0]), 0.05 * log.grf[late, 1], rtol=1e-6, err_msg="friction at cap"
    )
    strict = Simulator(robot, ground=ground).run(
        posture_controller(robot, q0), q0, np.zeros(5), 0.5
    )
    assert strict.failure is not None and strict.failure.kind == "slipped"
    assert "mm in this stance" in strict.failure.reason


def test_a_limp_robot_falls_and_the_log_is_kept_up_to_the_failure(robot):
    q0 = standing_configuration(robot)
    result = Simulator(robot).run(ConstantController(JointCommand()), q0, np.zeros(5), 5.0)
    assert not result.ok and result.failure.kind == "fell"
    assert result.log.t[-1] == result.failure.time < 5.0
    assert result.log.failure == result.failure
    with pytest.raises(SimulationError, match="fell"):
        result.raise_for_failure()


def test_an_ankle_torque_beyond_the_foot_tips_it(robot):
    q0 = standing_configuration(robot)
    posture = joint_positions(q0)
    # 40 N m on the ankle with R_y ~ 114 N puts the ZMP 0.35 m ahead: beyond the toe
    command = JointCommand(tau_ff=[40.0, 0.0, 0.0], q_ref=posture, kp=[0.0, 3e3, 3e3], kd=100.0)
    result = Simulator(robot).run(ConstantController(command), q0, np.zeros(5), 1.0)
    assert result.failure is not None and result.failure.kind == "tipped"
    assert "outside the foot" in result.failure.reason


def test_landing_against_a_riser_is_a_failure(robot):
    # moving forward, the toe meets the riser of a 1.8 cm step at x = 0.21 m below its top
    q0, v0, terrain = riser_approach(robot)
    result = Simulator(robot, terrain=terrain).run(posture_controller(robot, q0), q0, v0, 0.5)
    assert result.failure is not None and result.failure.kind == "riser", result.failure


def test_standing_on_a_step_carries_the_weight_at_the_step_height(robot):
    q0 = standing_configuration(robot, height=0.1)
    terrain = StepTerrain(edges=[-0.5], heights=[0.0, 0.1])
    result = Simulator(robot, terrain=terrain).run(
        posture_controller(robot, q0), q0, np.zeros(5), 1.0
    )
    assert result.ok, result.failure
    weight = robot.params.total_mass * robot.params.gravity
    np.testing.assert_allclose(result.log.grf[-1, 1], weight, rtol=1e-6)
    np.testing.assert_allclose(result.log.foot[-1, 1], 0.1 - weight / 1e6, atol=1e-9)


def test_stop_condition_and_events(robot):
    q0 = standing_configuration(robot, height=0.02)
    controller = posture_controller(robot, q0)

    def stop(observation, events):
        return any(e.kind == TOUCHDOWN for e in events) and observation.time > 0.1

    # a condition on the time is polled after every step by the python backend only
    result = Simulator(robot, backend="python").run(controller, q0, np.zeros(5), 2.0, stop=stop)
    assert result.ok and 0.1 < result.log.t[-1] < 0.1 + 1e-3 + 1e-12
    kinds = [e.kind for e in result.events]
    assert kinds[0] == TOUCHDOWN and TAKEOFF not in kinds[:1]
    assert result.log.phase[0] == 0 and result.log.phase[-1] == 1


@pytest.mark.parametrize("backend", ["python", "native", "compiled"])
def test_a_stop_condition_may_answer_with_the_end_time(robot, backend, native_or_skip):
    q0 = standing_configuration(robot, height=0.02)
    controller = posture_controller(robot, q0)

    def stop(observation, events):
        # polled at the touch-down by both backends: end the run at t = 0.1 s
        return 0.1 if any(e.kind == TOUCHDOWN for e in events) else False

    sim = Simulator(robot, backend=backend)
    result = sim.run(controller, q0, np.zeros(5), 2.0, stop=stop)
    # the former backends' names are aliases of the compiled one
    assert result.ok and result.log.meta["backend"] == "compiled"
    assert result.log.t[-1] == pytest.approx(0.1, abs=1e-12)  # the last step ends on it
    assert result.events[0].kind == TOUCHDOWN and result.events[0].time < 0.1


def test_a_stop_condition_with_a_bad_answer_is_rejected(robot):
    q0 = standing_configuration(robot, height=0.02)
    with pytest.raises(ConfigurationError, match="bool or a time"):
        Simulator(robot).run(
            posture_controller(robot, q0), q0, np.zeros(5), 0.1, stop=lambda o, e: "soon"
        )


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"dt": 0.0}, "dt_flight"),
        ({"dt_stance": 1.0}, "dt_stance"),
        ({"integrator": "rk4"}, "integrator"),
        ({"lift_off_clearance": -1.0}, "lift_off_clearance"),
    ],
)
def test_bad_simulator_settings_are_rejected(robot, kwargs, fragment):
    with pytest.raises(ConfigurationError, match=fragment):
        Simulator(robot, **kwargs)


def test_bad_initial_state_or_duration_is_rejected(robot):
    q0 = standing_configuration(robot)
    sim = Simulator(robot)
    controller = posture_controller(robot, q0)
    bad_q = q0.copy()
    bad_q[2] = 2.0
    with pytest.raises(ConfigurationError, match="unit pair"):
        sim.run(controller, bad_q, np.zeros(5), 1.0)
    with pytest.raises(ConfigurationError, match="duration"):
        sim.run(controller, q0, np.zeros(5), -1.0)


class Jump:
    """Crouch-free push: extend the leg hard for 0.12 s from 0.2 s, then hold."""

    def __init__(self, robot):
        self.params = robot.params

    def reset(self, observation):
        self.q0 = joint_positions(observation.q)

    def command(self, observation):
        target = self.q0.copy()
        if 0.2 < observation.time < 0.32:
            target = self.q0 + np.array([0.35, -0.7, 0.35])
        r_y = max(float(observation.contact.force[1]), 0.0)
        bounds = (-self.params.heel_length * r_y, self.params.toe_length * r_y)
        return JointCommand(q_ref=target, kp=800.0, kd=30.0, ankle_torque_bounds=bounds)


def test_a_jump_takes_off_and_lands_with_converged_footfall(robot):
    robot = unlimited_drives(robot)  # a jump beyond the knee drive (the integrator test)
    q0 = standing_configuration(robot)
    landings = []
    for dt in (1e-3, 5e-4):
        result = Simulator(robot, dt_flight=dt, dt_stance=dt / 2).run(
            Jump(robot), q0, np.zeros(5), 0.6
        )
        assert result.ok, result.failure
        log = result.log
        takeoff = next(e for e in result.events if e.kind == TAKEOFF)
        touchdown = next(e for e in result.events if e.kind == TOUCHDOWN)
        # take-off: the unloaded foot clears the surface by lift_off_clearance (located)
        np.testing.assert_allclose(takeoff.foot[1], 1e-4, atol=1e-12)
        # the ground never pulls
        assert log.grf[:, 1].min() >= 0.0
        flight = (log.t > takeoff.time) & (log.t < touchdown.time)
        assert not log.grf[flight].any() and (log.phase[flight] == 0).all()
        landings.append(touchdown.foot[0])
        assert touchdown.foot[0] < -0.1  # it did jump (backwards, about 0.24 m)
    # halving the step moves the landing footfall by less than 2 mm: the jump pushes with
    # a step change of the references and lands at 1.7 m/s rotating, a hard case (measured
    # 1.3 mm; between 1.25e-4 and 6.25e-5 s it still moves 0.3 mm)
    np.testing.assert_allclose(landings[0], landings[1], atol=2e-3)


class Counting:
    """A ramp of the knee reference, counting the calls."""

    def __init__(self):
        self.calls = []

    def reset(self, observation):
        self.q0 = joint_positions(observation.q)

    def command(self, observation):
        self.calls.append(observation.time)
        rate = np.array([0.0, 2.0, 0.0])
        return JointCommand(
            q_ref=self.q0 + rate * observation.time, v_ref=rate, kp=2000.0, kd=50.0
        )


def test_control_period_holds_commands_and_interpolates_the_references(robot):
    q0 = standing_configuration(robot, height=1.0)  # no contact within 0.2 s
    every, held = Counting(), Counting()
    a = Simulator(robot, dt=5e-4).run(every, q0, np.zeros(5), 0.2)
    b = Simulator(robot, dt=5e-4, control_period=2e-3).run(held, q0, np.zeros(5), 0.2)
    assert len(every.calls) == len(a.log) and len(held.calls) == 101
    np.testing.assert_allclose(np.diff(held.calls), 2e-3, atol=1e-12)
    # the servo interpolates q_ref + v_ref (t - t_cmd): the knee follows the same ramp
    # as with a call per step (identical references; round-off only)
    np.testing.assert_allclose(b.log.q[-1], a.log.q[-1], atol=1e-9)
