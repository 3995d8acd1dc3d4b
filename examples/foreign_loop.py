"""Drive pinhop's hopping controller from a physics loop that is not pinhop's simulator.

The decoupling proof of the controller interface: a minimal loop written here with
``scipy.integrate.solve_ivp`` over Pinocchio, on the paper's own ideal contact model (rigid
flat ground, the foot pinned in stance), runs hops of section 4.1 with
:class:`pinhop.control.hopping.HoppingController`, talking to it only through
:class:`~pinhop.control.interface.Observation` (time, q, v, contact) in and
:class:`~pinhop.control.interface.JointCommand` out (its ``torque`` method). Nothing from
``pinhop.sim`` is imported.

The loop:

* **Flight**: ``a = pin.aba(q, v, tau)``, the ankle torque dropped (the foot is massless).
* **Stance**: the foot pinned, KKT form ``M a + h = tau + J^T R``, ``J a + Jdot v = 0``
  (J the world x-y rows of the ankle point's Jacobian, R the ground reaction on the leg).
  The massless foot passes the ankle torque on only while the ZMP stays in the foot,
  ``-l_F2 R_y <= tau_A <= l_F1 R_y`` (a larger torque would tip the foot), so the torque
  the leg feels saturates there; it vanishes with R_y, continuous with flight.
* **Events**, located by solve_ivp: the foot height crossing 0 downward is a touch-down,
  a perfectly inelastic impact ``v+ = v- - M^-1 J^T (J M^-1 J^T)^-1 J v-``; R_y crossing 0
  downward is a lift-off.
* **The release.** The paper's take-off is degenerate: R_y and the foot's acceleration reach
  zero together, and the pinned foot's R_x does not (it cannot, at R_y = 0, within any
  friction cone). If at R_y = 0 the free foot would accelerate into the ground, pinning
  and flight are both inconsistent, so the foot slides on (normal contact, Coulomb friction
  ``R_x = -mu R_y sign(xdot_F)``) until R_y of the sliding contact reaches zero; it sticks
  again if it stops. Without this the foot chatters at every take-off.
* **Control**: a period of 1 ms; the command is held over the period and its PD law is
  evaluated at every stage of the integrator, as a servo drive would, with the reference
  angles run forward at the reference rates (``q_ref + v_ref (t - t_cmd)``, as the interface
  allows; a plain hold lags the references by up to 1 ms, tens of N m at the stance gains).
  After an event the controller is asked again at once (at a touch-down it sees the
  pre-impact velocity), and the contact mode after a release is chosen with that command.
* **Configuration**: solve_ivp integrates on the tangent space around the configuration at
  the start of each interval, ``q = pin.integrate(q_k, dq)``, with
  ``d(dq)/dt = dIntegrate_dv(q_k, dq)^-1 v``, so the planar joint's (cos, sin) pair stays unit.

Run it: ``python examples/foreign_loop.py [--hops 3] [--json]``. Headless; prints the step
lengths and theta3 at each touch-down.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from pinhop.control.hopping import HoppingController
from pinhop.control.interface import (
    ContactInfo,
    JointCommand,
    Observation,
    joint_positions,
    joint_velocities,
)
from pinhop.model.robot import Robot, load_robot
from pinhop.planning.flight import PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN
from pinhop.planning.sequence import HopSpec

FLIGHT, STICK, SLIDE = "flight", "stick", "slide"
#: Control period [s].
CONTROL_PERIOD = 1e-3
#: Friction coefficient of the sliding release at take-off [-].
FRICTION = 0.8
#: Lowest COG height [m] before the run counts as a fall.
MIN_COG_HEIGHT = 0.3
#: Integration tolerances: tight, so the loop's own error stays far below what is checked.
RTOL, ATOL = 1e-9, 1e-11


@dataclass
class ForeignLoopResult:
    """What the foreign loop measured.

    Attributes:
        footholds: Foot position at each touch-down [m], (X_F, Y_F).
        touchdown_times: Time of each touch-down [s].
        theta3_touchdown: Body angle just before each impact [rad].
        takeoff_foot: Foot position at the first take-off [m].
        slide: Largest distance the foot slid in one release [m].
        failure: Why the run stopped early, None if it completed.
    """

    footholds: list[tuple[float, float]] = field(default_factory=list)
    touchdown_times: list[float] = field(default_factory=list)
    theta3_touchdown: list[float] = field(default_factory=list)
    takeoff_foot: tuple[float, float] = (0.0, 0.0)
    slide: float = 0.0
    failure: str | None = None

    @property
    def step_lengths(self) -> list[float]:
        """Horizontal distance between consecutive footholds [m], the first from take-off."""
        xs = [self.takeoff_foot[0]] + [f[0] for f in self.footholds]
        return [b - a for a, b in zip(xs[:-1], xs[1:], strict=True)]


class RigidGroundLoop:
    """The robot on a rigid flat ground (y = 0): pinned, sliding or flying.

    Args:
        robot: The robot (Pinocchio model with the planar root joint at the ankle F).
        friction: Coulomb coefficient of the sliding release [-].
    """

    def __init__(self, robot: Robot, friction: float = FRICTION) -> None:
        self.model = robot.model
        self.data = self.model.createData()
        self.foot_frame = robot.ankle_frame
        self.nv = self.model.nv
        self.toe = robot.params.toe_length
        self.heel = robot.params.heel_length
        self.friction = friction
        #: Direction (+1 forward, -1 backward) of the current slide.
        self.slide_direction = 0.0

    # -- kinematics ----------------------------------------------------------------------

    def foot(self, q: np.ndarray) -> np.ndarray:
        """World (x, y) of the ankle point F [m]."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.foot_frame].translation[:2].copy()

    def foot_jacobian(self, q: np.ndarray) -> np.ndarray:
        """World x-y rows of the ankle point's Jacobian, shape (2, nv)."""
        jac = pin.computeFrameJacobian(
            self.model, self.data, q, self.foot_frame, pin.LOCAL_WORLD_ALIGNED
        )
        return jac[:2].copy()

    def foot_motion(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """World velocity and acceleration of F [m/s, m/s^2]."""
        pin.forwardKinematics(self.model, self.data, q, v, a)
        pin.updateFramePlacements(self.model, self.data)
        frame, world = self.foot_frame, pin.LOCAL_WORLD_ALIGNED
        velocity = pin.getFrameVelocity(self.model, self.data, frame, world).linear[:2]
        accel = pin.getFrameClassicalAcceleration(self.model, self.data, frame, world).linear[:2]
        return velocity.copy(), accel.copy()

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Symmetric joint-space inertia matrix M(q)."""
        mass = pin.crba(self.model, self.data, q)
        return np.triu(mass) + np.triu(mass, 1).T

    # -- dynamics ------------------------------------------------------------------------

    def contact_dynamics(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, mode: str
    ) -> tuple[np.ndarray, np.ndarray]:
        """Acceleration and ground reaction R = (R_x, R_y) [N] in a contact mode.

        STICK pins the foot (two constraints, R free); SLIDE keeps it on the ground (one
        constraint) with ``R_x = -mu s R_y``. The ankle torque ``tau[2]`` saturates at the
        ZMP window of the current R_y; R is affine in it, so the saturated torque solves a
        linear equation.
        """
        nv = self.nv
        mass = self.mass_matrix(q)
        bias = pin.nonLinearEffects(self.model, self.data, q, v)
        jac = self.foot_jacobian(q)
        _, jdot_v = self.foot_motion(q, v, np.zeros(nv))
        if mode == STICK:
            rows, rows_bias = jac, jdot_v
            force_map = jac.T  # generalized force of R
            to_reaction = np.eye(2)
        else:
            s, mu = self.slide_direction, self.friction
            rows, rows_bias = jac[1:], jdot_v[1:]
            force_map = (jac[1] - mu * s * jac[0])[:, None]
            to_reaction = np.array([[-mu * s], [1.0]])
        k = rows.shape[0]
        kkt = np.zeros((nv + k, nv + k))
        kkt[:nv, :nv] = mass
        kkt[:nv, nv:] = -force_map
        kkt[nv:, :nv] = rows
        tau_rest = tau.copy()
        tau_a = float(tau_rest[2])
        tau_rest[2] = 0.0
        unit = np.zeros(nv + k)
        unit[2] = 1.0  # the ankle torque's column
        sol = np.linalg.solve(
            kkt, np.column_stack([np.concatenate([tau_rest - bias, -rows_bias]), unit])
        )
        base, per_torque = sol[:, 0], sol[:, 1]
        r_y0 = (to_reaction @ base[nv:])[1]  # R_y = r_y0 + r_y1 tau_A
        r_y1 = (to_reaction @ per_torque[nv:])[1]
        r_y = r_y0 + r_y1 * tau_a
        if tau_a > self.toe * r_y:
            tau_a = self.toe * r_y0 / (1.0 - self.toe * r_y1)
        elif tau_a < -self.heel * r_y:
            tau_a = -self.heel * r_y0 / (1.0 + self.heel * r_y1)
        x = base + tau_a * per_torque
        return x[:nv], to_reaction @ x[nv:]

    def impact(self, q: np.ndarray, v_minus: np.ndarray) -> np.ndarray:
        """Post-impact velocity of a perfectly inelastic impact at the foot."""
        jac = self.foot_jacobian(q)
        mass_inv_jt = np.linalg.solve(self.mass_matrix(q), jac.T)
        impulse = np.linalg.solve(jac @ mass_inv_jt, jac @ v_minus)
        return v_minus - mass_inv_jt @ impulse

    @staticmethod
    def generalized_force(torque: np.ndarray, mode: str) -> np.ndarray:
        """Pinocchio ``tau`` from joint torques (ankle, knee, hip); no ankle torque in flight."""
        tau = np.zeros(5)
        tau[2:5] = torque
        if mode == FLIGHT:
            tau[2] = 0.0  # the massless foot cannot pass an ankle torque on in the air
        return tau

    @staticmethod
    def actuator_torque(
        command: JointCommand, elapsed: float, q: np.ndarray, v: np.ndarray
    ) -> np.ndarray:
        """Joint torques of the servo law ``elapsed`` seconds after the command [N m].

        Shifting the measured angles back by ``v_ref elapsed`` is the same as running the
        references forward, so :meth:`JointCommand.torque` (with its ankle clip) does it all.
        """
        return command.torque(joint_positions(q) - command.v_ref * elapsed, joint_velocities(v))

    def acceleration(
        self,
        q: np.ndarray,
        v: np.ndarray,
        command: JointCommand,
        mode: str,
        elapsed: float = 0.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Acceleration and ground reaction [N] (zero in flight) under ``command``."""
        torque = self.actuator_torque(command, elapsed, q, v)
        tau = self.generalized_force(torque, mode)
        if mode == FLIGHT:
            return pin.aba(self.model, self.data, q, v, tau).copy(), np.zeros(2)
        return self.contact_dynamics(q, v, tau, mode)

    # -- events --------------------------------------------------------------------------

    def events(
        self, mode: str, command: JointCommand, t_cmd: float
    ) -> list[Callable[[float, np.ndarray, np.ndarray], float]]:
        """Event functions ``f(t, q, v)`` of ``mode`` (each fires crossing 0 downward)."""
        if mode == FLIGHT:
            return [lambda t, q, v: float(self.foot(q)[1])]  # foot height

        def normal_force(t: float, q: np.ndarray, v: np.ndarray) -> float:
            return float(self.acceleration(q, v, command, mode, t - t_cmd)[1][1])

        if mode == STICK:
            return [normal_force]
        s = self.slide_direction
        return [normal_force, lambda t, q, v: float(s * self.foot_motion(q, v, 0 * v)[0][0])]

    def release(self, q: np.ndarray, v: np.ndarray, command: JointCommand) -> str:
        """Mode of a foot on the ground at R_y <= 0: flight, or a slide if F would sink."""
        a_free, _ = self.acceleration(q, v, command, FLIGHT)
        if self.foot_motion(q, v, a_free)[1][1] >= 0.0:
            return FLIGHT
        _, reaction = self.acceleration(q, v, command, STICK)
        self.slide_direction = -math.copysign(1.0, reaction[0])  # slides against friction
        return SLIDE

    # -- integration ---------------------------------------------------------------------

    def advance(
        self,
        t0: float,
        t1: float,
        q0: np.ndarray,
        v0: np.ndarray,
        command: JointCommand,
        t_cmd: float,
        mode: str,
    ) -> tuple[float, np.ndarray, np.ndarray, int | None]:
        """Integrate from ``t0`` to ``t1`` or to the first event of ``mode``.

        ``command`` was issued at ``t_cmd`` and is held over the interval.

        Returns:
            ``(t, q, v, event)``: the time reached, the state there, and the index in
            :meth:`events` of the event that stopped the interval (None if none did).
        """
        nv, model = self.nv, self.model

        def unpack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return pin.integrate(model, q0, x[:nv]), x[nv:]

        def rhs(_t: float, x: np.ndarray) -> np.ndarray:
            q, v = unpack(x)
            jac = pin.dIntegrate(model, q0, x[:nv], pin.ArgumentPosition.ARG1)
            a, _ = self.acceleration(q, v, command, mode, _t - t_cmd)
            return np.concatenate([np.linalg.solve(jac, v), a])

        def wrap(
            fn: Callable[[float, np.ndarray, np.ndarray], float],
        ) -> Callable[[float, np.ndarray], float]:
            def event(t: float, x: np.ndarray) -> float:
                return fn(t, *unpack(x))

            event.terminal = True  # type: ignore[attr-defined]
            event.direction = -1.0  # type: ignore[attr-defined]
            return event

        sol = solve_ivp(
            rhs,
            (t0, t1),
            np.concatenate([np.zeros(nv), v0]),
            method="DOP853",
            events=[wrap(fn) for fn in self.events(mode, command, t_cmd)],
            rtol=RTOL,
            atol=ATOL,
        )
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp failed at t = {sol.t[-1]:.4f} s: {sol.message}")
        if sol.status == 1:
            index = min(
                (i for i, times in enumerate(sol.t_events) if times.size),
                key=lambda i: sol.t_events[i][0],
            )
            q, v = unpack(sol.y_events[index][0])
            return float(sol.t_events[index][0]), q, np.array(v), index
        q, v = unpack(sol.y[:, -1])
        return float(sol.t[-1]), q, np.array(v), None


def paper_hops(count: int) -> list[HopSpec]:
    """``count`` hops of section 4.1 (1 m/s, 0.4 m, flat)."""
    spec = HopSpec(objective=PAPER_OBJECTIVE, takeoff=PAPER_TAKEOFF, touchdown=PAPER_TOUCHDOWN)
    return [spec] * count


def theta3(q: np.ndarray) -> float:
    """Absolute body angle theta3 = theta1 + theta12 + theta23 [rad]."""
    return math.atan2(q[3], q[2]) + q[4] + q[5]


def run_foreign_loop(
    hops: int = 3, period: float = CONTROL_PERIOD, robot: Robot | None = None
) -> ForeignLoopResult:
    """Run ``hops`` hops of section 4.1 with the controller in the rigid-ground loop.

    Args:
        hops: Number of flights (the run ends at the last touch-down).
        period: Control period [s].
        robot: The robot; default :func:`pinhop.model.robot.load_robot`.

    Returns:
        Footholds, touch-down times and body angles, and the failure if any.
    """
    robot = robot if robot is not None else load_robot()
    controller = HoppingController(robot, paper_hops(hops))
    loop = RigidGroundLoop(robot)
    q, v = controller.initial_state()
    t, mode = 0.0, FLIGHT
    result = ForeignLoopResult(takeoff_foot=tuple(loop.foot(q)))  # type: ignore[arg-type]
    t_end = 3.0 * hops * PAPER_OBJECTIVE.step_length / PAPER_OBJECTIVE.velocity + 0.5
    reaction = np.zeros(2)
    v_seen = v  # what the controller observes: v-, not v+, at a touch-down
    slide_start = 0.0

    def observe() -> Observation:
        contact = ContactInfo(mode != FLIGHT, loop.foot(q), reaction.copy(), None)
        return Observation(t, q.copy(), v_seen.copy(), contact)

    observation = observe()
    controller.reset(observation)
    released = False  # the pinned foot's R_y just reached 0: choose the next mode
    while t < t_end:
        command, t_cmd = controller.command(observation), t
        if controller.done:
            break
        if released:
            released = False
            mode = loop.release(q, v, command)
            slide_start = float(loop.foot(q)[0])
        t, q, v, event = loop.advance(t, t + period, q, v, command, t_cmd, mode)
        v_seen = v
        if event is not None and mode == FLIGHT:
            result.footholds.append(tuple(float(x) for x in loop.foot(q)))  # type: ignore[arg-type]
            result.touchdown_times.append(t)
            result.theta3_touchdown.append(theta3(q))
            mode = STICK
            v = loop.impact(q, v)
        elif event is not None and mode == STICK:
            released = True
        elif event is not None:  # SLIDE: lift-off (0) or the foot stopped (1)
            result.slide = max(result.slide, abs(float(loop.foot(q)[0]) - slide_start))
            mode = FLIGHT if event == 0 else STICK
        reaction = loop.acceleration(q, v, command, mode, t - t_cmd)[1]
        pin.centerOfMass(loop.model, loop.data, q)
        if loop.data.com[0][1] < MIN_COG_HEIGHT:
            result.failure = f"fell at t = {t:.3f} s (COG {loop.data.com[0][1]:.3f} m high)"
            break
        observation = observe()
    else:
        result.failure = f"did not finish {hops} hops in {t_end:.2f} s"
    return result


def main(argv: list[str] | None = None) -> int:
    """Command line: run the loop, print the step lengths and theta3 at touch-down."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--hops", type=int, default=3, help="number of flights (default 3)")
    parser.add_argument(
        "--period", type=float, default=CONTROL_PERIOD, help="control period [s] (default 1e-3)"
    )
    parser.add_argument("--json", action="store_true", help="also print one JSON line")
    args = parser.parse_args(argv)
    if args.hops < 1 or not (math.isfinite(args.period) and args.period > 0):
        parser.error("--hops must be >= 1 and --period > 0")
    result = run_foreign_loop(args.hops, args.period)
    for k, (step, th3) in enumerate(zip(result.step_lengths, result.theta3_touchdown, strict=True)):
        print(
            f"hop {k}: step length {1e3 * step:7.2f} mm, "
            f"theta3 at touch-down {math.degrees(th3):7.3f} deg"
        )
    print(f"largest slide at take-off: {1e3 * result.slide:.3f} mm")
    if result.failure is not None:
        print(f"FAILED: {result.failure}")
    if args.json:
        print(
            json.dumps(
                {
                    "step_lengths": result.step_lengths,
                    "theta3_touchdown": result.theta3_touchdown,
                    "touchdown_times": result.touchdown_times,
                    "slide": result.slide,
                    "failure": result.failure,
                }
            )
        )
    return 0 if result.failure is None else 1


if __name__ == "__main__":
    sys.exit(main())
