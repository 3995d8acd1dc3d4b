"""Oracle: the simulator's run loop in pure Python (the slow reference of the compiled one).

This is the Python backend pinhop ran before its physics moved to C++ (``src/``): the
same loop (ground of :mod:`oracle.ground`, integrators, flight projection and event
location of :mod:`oracle.integrator`, the actuator law with the drives' limits, the failure
criteria), operation for operation. :class:`OracleBackend` implements
:class:`pinhop.sim.backends.Backend`, so ``Simulator(robot, backend=OracleBackend())`` runs
a setup on it. It polls a stop condition at every step, whatever its polling. About 35 us
per step: for tests only.
"""

from __future__ import annotations

import dataclasses
import math
import time as _time
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np
import pinocchio as pin

from pinhop.control.interface import ContactInfo, Controller, JointCommand, Observation, wrap_angle
from pinhop.errors import PinhopError, SimulationError
from pinhop.sim.disturbance import NO_PUSH, PushTimeline, generalized_force
from pinhop.sim.ground import TIP_LIMIT
from pinhop.sim.log import TAKEOFF, TOUCHDOWN, ContactEvent, FailureReport, LogRecorder
from pinhop.sim.native.layout import ENUMS
from pinhop.sim.setup import DIVERGED_SPEED as _DIVERGED_SPEED
from pinhop.sim.setup import (
    EVENT_TOLERANCE,
    SimulationResult,
    SimulationSettings,
    drive_limits,
    failure_report,
)
from pinhop.sim.setup import RISER_DEPTH as _RISER_DEPTH
from pinhop.sim.stop import StopCondition, verdict

from .ground import GroundModel
from .integrator import (
    ActuatorLaw,
    FlightInvariants,
    Integrator,
    LinearlyImplicitIntegrator,
    SemiImplicitEulerIntegrator,
    locate_root,
)
from .pivot import Pivot, PivotingRun

_NO_FORCE = np.zeros(2)
_NO_FORCE.flags.writeable = False
_INTEGRATORS: dict[str, type[LinearlyImplicitIntegrator] | type[SemiImplicitEulerIntegrator]] = {
    "implicit": LinearlyImplicitIntegrator,
    "euler": SemiImplicitEulerIntegrator,
}
FLIGHT, LOADED, UNLOADED = ENUMS["FLIGHT"], ENUMS["LOADED"], ENUMS["UNLOADED"]
PIVOT = ENUMS["PIVOT"]
_MODE_EVENTS = {
    FLIGHT: ("touch-down",),
    LOADED: ("unload",),
    UNLOADED: ("take-off", "reload"),
    PIVOT: ("take-off", "flat"),
}
_PHASE_EVENTS = ("touch-down", "take-off")


def foot_state(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World position and velocity of the ankle F from ``q, v``."""
    x, y, c, s, _, _ = q.tolist()
    vx, vy, _, _, _ = v.tolist()
    return np.array([x, y]), np.array([c * vx - s * vy, s * vx + c * vy])


def _check_schedule(schedule: Any, time: float) -> None:
    """Raise :class:`SimulationError` for a schedule that has expired at ``time``."""
    if schedule.expired(time):
        raise SimulationError(
            "the controller returned a schedule that has already expired "
            f"(at {schedule.expires_at:.6f} s, now {time:.6f} s)"
        )


class OracleBackend:
    """The pure-Python run loop behind :class:`pinhop.sim.backends.Backend`."""

    name = "oracle"

    def supports(self, settings: SimulationSettings, controller: Controller) -> str | None:
        """Any setup (the oracle needs nothing but the terrain's height and slope)."""
        return None

    def run(
        self,
        settings: SimulationSettings,
        controller: Controller,
        q0: np.ndarray,
        v0: np.ndarray,
        t0: float,
        t_end: float,
        stop: StopCondition | None,
        recorder: LogRecorder,
    ) -> SimulationResult:
        """Simulate in Python."""
        run = _Run(settings, controller, np.array(q0, dtype=float), np.array(v0, dtype=float),
                   t0, recorder)
        return run.execute(t_end, stop)


class _Run(PivotingRun):
    """The mutable state of one :meth:`Simulator.run` (kept out of the Simulator)."""

    def __init__(
        self,
        sim: SimulationSettings,
        controller: Controller,
        q: np.ndarray,
        v: np.ndarray,
        t0: float,
        recorder: LogRecorder,
    ) -> None:
        self.sim = sim
        self.model = sim.robot.model
        self.data = self.model.createData()
        self.ground = GroundModel(sim.ground, sim.terrain,
                                  (sim.robot.params.toe_length, sim.robot.params.heel_length))
        self.pivot: Pivot | None = None  # PIVOT: the point the foot turns about
        self.params = sim.robot.params
        self.criteria = sim.failure
        self.controller = controller
        self.integrator: Integrator = _INTEGRATORS[sim.integrator](self.model)
        self.effort, self.speed_limit = drive_limits(self.model)
        self.t = float(t0)
        self.q = q
        self.v = v
        self.recorder = recorder
        self.steps = 0
        self.last_zmp: float | None = None
        self.slip = 0.0
        self.failure: FailureReport | None = None
        self.command_time = self.t
        self.t_start = self.t
        self.saturated = np.zeros(3, dtype=bool)
        self._step_start_x = float(q[0])
        self.anchor = np.array(q[:2], dtype=float)
        foot, velocity = foot_state(q, v)
        self.foot, self.velocity = foot, velocity
        self.mode = LOADED  # a foot that starts in the ground stands (the stance reach)
        contact = self.ground.force(foot, velocity, self.anchor)
        depth, trial = contact.penetration, contact.normal_trial
        if depth < 0.0 or (depth == 0.0 and trial < 0.0):
            self.mode = FLIGHT
        else:
            self.mode = LOADED if trial >= 0.0 else UNLOADED
        self.contact = contact if self.mode != FLIGHT else None
        self.invariants = FlightInvariants(self.model) if sim.flight_projection else None
        if self.invariants is not None and self.mode == FLIGHT:
            self.invariants.start(self.t, q, v)
        self.timeline = PushTimeline(sim.pushes, self.model, self.t, self.mode == FLIGHT)
        self.push = NO_PUSH
        self.push_data = self.model.createData()

    @property
    def mode(self) -> int:
        """FLIGHT, LOADED, UNLOADED or PIVOT (the ground's reach follows it)."""
        return self._mode

    @mode.setter
    def mode(self, value: int) -> None:
        self._mode = value
        self.ground.stance = value != FLIGHT

    @property
    def stance(self) -> bool:
        """True between a touch-down and the next take-off."""
        return self.mode != FLIGHT

    # -- one step's pieces ---------------------------------------------------------------

    def observe(self) -> Observation:
        """Observation of the current state."""
        q, v = self.q, self.v
        q.flags.writeable = False
        v.flags.writeable = False
        if self.contact is not None:
            info = ContactInfo(True, self.foot, self.contact.force, self.last_zmp)
        else:
            info = ContactInfo(False, self.foot, _NO_FORCE, None)
        return Observation(self.t, q, v, info)

    def actuator_law(self, command: JointCommand, elapsed: float = 0.0) -> ActuatorLaw:
        """Generalized torques and gains of a command at the current state.

        The servo interpolates its references: ``q_ref + v_ref elapsed`` for a command
        given ``elapsed`` seconds ago.
        """
        _, _, c1, s1, knee_q, hip_q = self.q.tolist()
        _, _, ankle_v, knee_v, hip_v = self.v.tolist()
        kp_a, kp_k, kp_h = command.kp.tolist()
        kd_a, kd_k, kd_h = command.kd.tolist()
        qr_a, qr_k, qr_h = command.q_ref.tolist()
        vr_a, vr_k, vr_h = command.v_ref.tolist()
        ff_a, ff_k, ff_h = command.tau_ff.tolist()
        if elapsed:
            qr_a, qr_k, qr_h = qr_a + vr_a * elapsed, qr_k + vr_k * elapsed, qr_h + vr_h * elapsed
        r_ankle, r_knee, r_hip = vr_a - ankle_v, vr_k - knee_v, vr_h - hip_v
        knee = ff_k + kp_k * (qr_k - knee_q) + kd_k * r_knee
        hip = ff_h + kp_h * (qr_h - hip_q) + kd_h * r_hip
        if self.mode == FLIGHT:
            # The massless foot: the ankle torque has nothing to act on in flight.
            ankle = kp_a = kd_a = 0.0
        else:
            raw = ff_a + kp_a * wrap_angle(qr_a - math.atan2(s1, c1)) + kd_a * r_ankle
            normal = float(self.contact.normal) if self.contact is not None else 0.0
            ankle = command.clip_ankle(raw, normal)
            if ankle != raw or self.mode == PIVOT:
                # Clipped, or the foot pivoting (its cross force -tau / L), the ankle torque
                # is a constant: no PD terms in the implicit solve.
                kp_a = kd_a = 0.0
        # the drives' torque-speed line (knee, hip): see pinhop.sim.simulator
        saturated = [False, False, False]
        torques, gains = [knee, hip], [[kp_k, kd_k], [kp_h, kd_h]]
        for j in (1, 2):
            effort, limit = float(self.effort[j]), float(self.speed_limit[j])
            if not effort < math.inf:
                continue
            w = float(self.v[2 + j])
            up = down = 1.0
            if limit < math.inf:
                up = min(max(1.0 - w / limit, 0.0), 1.0)
                down = min(max(1.0 + w / limit, 0.0), 1.0)
            hi, lo = effort * up, -effort * down
            tau = torques[j - 1]
            if tau > hi or tau < lo:
                torques[j - 1] = hi if tau > hi else lo
                gains[j - 1] = [0.0, 0.0]
                saturated[j] = True
        knee, hip = torques
        (kp_k, kd_k), (kp_h, kd_h) = gains
        self.saturated = np.array(saturated)
        law = np.array([
            0.0, 0.0, ankle, knee, hip,
            0.0, 0.0, kp_a, kp_k, kp_h,
            0.0, 0.0, kd_a, kd_k, kd_h,
            0.0, 0.0, r_ankle, r_knee, r_hip,
        ])
        return ActuatorLaw(law[0:5], law[5:10], law[10:15], law[15:20])

    def record(self, torque: np.ndarray) -> float | None:
        """Log the current row; returns the ZMP (None in flight)."""
        force = self.contact.force if self.contact is not None else _NO_FORCE
        zmp = None
        if self.contact is not None and force[1] > 0.0:
            zmp = float(torque[2]) / float(force[1])
        self.recorder.append(
            self.t, self.q, self.v, torque, self.mode != FLIGHT, self.foot, force, zmp,
            self.saturated,
        )
        return zmp

    def check(self, torque: np.ndarray) -> FailureReport | None:
        """The first failure criterion the current row violates, if any."""
        crit, q = self.criteria, self.q
        q0, q1, c1, s1, q4, q5 = q.tolist()
        speed = max(map(abs, self.v.tolist()))
        if not (math.isfinite(q0 + q1 + c1 + s1 + q4 + q5) and speed < _DIVERGED_SPEED):
            return self._failure("FAILURE_DIVERGED", speed)
        if crit.min_cog_height is not None:
            com_x, com_y, _ = pin.centerOfMass(self.model, self.data, q).tolist()
            height = com_y - self.ground.terrain.height(com_x)
            if height < crit.min_cog_height:
                return self._failure("FAILURE_LOW_COG", height)
        if crit.max_body_tilt is not None:
            theta3 = math.atan2(s1, c1) + q4 + q5
            tilt = abs(wrap_angle(theta3 - 0.5 * math.pi))
            if tilt > crit.max_body_tilt:
                return self._failure("FAILURE_TILT", tilt)
        contact = self.contact
        if contact is None:
            return None
        depth, normal = contact.penetration, contact.normal
        if crit.max_penetration is not None and depth > crit.max_penetration:
            return self._failure("FAILURE_PENETRATION", depth)
        if self.mode == PIVOT and self.pivot is not None:
            turned = self.pivot.rotation(self.foot)
            if crit.zmp_tolerance is not None and abs(turned) > TIP_LIMIT:
                px, py = self.pivot.point.tolist()
                return failure_report(ENUMS["FAILURE_ROLLED"], (turned, px, py), self.t,
                                      self.sim)
        elif crit.zmp_tolerance is not None:
            tau_a = float(torque[2])
            toe, heel = self.params.toe_length, self.params.heel_length
            tol = crit.zmp_tolerance
            if tau_a > (toe + tol) * normal + 1e-9 or tau_a < -(heel + tol) * normal - 1e-9:
                return self._failure("FAILURE_TIPPED", tau_a, normal)
        if crit.max_slip is not None and self.slip > crit.max_slip:
            return self._failure("FAILURE_SLIPPED", self.slip)
        return None

    def _failure(self, code: str, a: float, b: float = 0.0) -> FailureReport:
        return failure_report(ENUMS[code], (a, b, 0.0), self.t, self.sim)

    def _event_value(self, kind: str, foot: np.ndarray, velocity: np.ndarray) -> float:
        """Event function of ``kind``: <= 0 before the event, > 0 after it [N or m]."""
        ground = self.ground
        if self.mode == PIVOT and self.pivot is not None:
            return self.pivot.event(kind, foot, self.sim.lift_off_clearance)
        if kind == "touch-down":
            return ground.penetration(foot)
        if kind == "take-off":
            return -ground.penetration(foot) - self.sim.lift_off_clearance
        if kind == "reload":
            return ground.psi(foot, velocity)
        # unload: the force k d + c d_dot reaches 0 (or the foot rises above the surface)
        return -ground.psi(foot, velocity)

    def _pending_events(
        self, foot: np.ndarray, velocity: np.ndarray, clip_events: bool
    ) -> list[str]:
        """Mode changes that happened over a step ending at (foot, velocity)."""
        return [
            kind
            for kind in _MODE_EVENTS[self.mode]
            if (clip_events or kind in _PHASE_EVENTS)
            and self._event_value(kind, foot, velocity) > 0.0
        ]

    def _commands(
        self, controller: Controller
    ) -> Callable[[Observation], tuple[JointCommand, float]]:
        """``observation -> (command, expiry time)`` for a controller.

        A :class:`~pinhop.control.interface.ScheduledController` answers through its
        schedule (the same command), whose expiry the steps then end on; another controller
        never expires.
        """
        schedule = getattr(controller, "schedule", None)
        if not callable(schedule):
            command = controller.command
            return lambda observation: (command(observation), math.inf)
        events = self.recorder.events
        held: list[Any] = [None, -1]  # the schedule, and the event count it was asked at

        def ask(observation: Observation) -> tuple[JointCommand, float]:
            # As the native backend does: a new schedule at each contact event and expiry,
            # the held one in between.
            current = held[0]
            if current is None or held[1] != len(events) or current.expired(observation.time):
                current = schedule(observation)
                _check_schedule(current, observation.time)
                held[0], held[1] = current, len(events)
            return current.command(observation), current.expires_at

        return ask

    def advance(self, command: JointCommand, actuators: ActuatorLaw, t_end: float) -> None:
        """One step up to ``t_end`` at most, ending exactly on it when it reaches it."""
        self._advance(command, actuators, t_end)
        if abs(self.t - t_end) <= EVENT_TOLERANCE:
            self.t = t_end  # t + (t_end - t) may miss t_end by an ulp; instants are exact

    def _advance(self, command: JointCommand, actuators: ActuatorLaw, t_end: float) -> None:
        """One step from the current state, split at a contact event if one occurs.

        A touch-down or take-off ends the step there (the controller sees the event). An
        unloading or reloading of the ground splits the step once: the rest of it is taken
        with the other force law, without a second split, so a foot that rides the relaxing
        ground (the force hovering at zero) costs at most two solves per step instead of
        an endless sequence of vanishing steps.
        """
        step = min(self.sim.dt_flight if self.mode == FLIGHT else self.sim.dt_stance,
                   t_end - self.t)
        used, event = self._substep(actuators, step, clip_events=True)
        self.steps += 1
        if event in _PHASE_EVENTS or event is None:
            return
        rest = step - used
        if rest > EVENT_TOLERANCE:
            law = self.actuator_law(command, self.t - self.command_time)
            self._substep(law, rest, clip_events=False)
            # The rest was not split: settle the force law on the state it ends in.
            contact = self.contact
            if contact is not None and contact.penetration > 0.0:
                if self.mode == LOADED and contact.normal_trial < 0.0:
                    self.mode = UNLOADED
                elif self.mode == UNLOADED and contact.normal_trial > 0.0:
                    self.change_mode("reload")
                    self.contact = self._force(self.foot, self.velocity)

    def _substep(
        self, actuators: ActuatorLaw, step: float, clip_events: bool
    ) -> tuple[float, str | None]:
        """Advance by ``step`` or up to the first mode change; returns (time used, event)."""
        integ, ground = self.integrator, self.ground
        self._step_start_x = float(self.q[0])
        if self.contact is not None:
            self._pivot_hook(float(actuators.torque[2]))
        q, v, contact, mode = self.q, self.v, self.contact, self.mode
        loaded = mode in (LOADED, PIVOT) and contact is not None
        pushing = self.push.joint > 0
        if pushing:  # the external force enters as the feed-forward torque does
            gen, point = generalized_force(self.model, self.push_data, q, self.push)
            actuators = dataclasses.replace(actuators, torque=actuators.torque + gen)
        integ.prepare(
            q, v, actuators, self._linearize(contact) if contact is not None and loaded else None
        )
        invariants = self.invariants if mode == FLIGHT else None
        if pushing and invariants is not None:  # restarted with the push's share
            invariants.start(self.t, q, v)
            invariants.push(self.push.force, point)
        t0 = self.t

        def advance(s: float) -> tuple[np.ndarray, np.ndarray]:
            q_s, v_s = integ.advance(s)
            if invariants is not None:
                q_s, v_s = invariants.project(t0 + s, q_s, v_s)
            return q_s, v_s

        q1, v1 = advance(step)
        foot1, velocity1 = foot_state(q1, v1)
        events = self._pending_events(foot1, velocity1, clip_events)
        end = None  # the ground force at the end state, when it is a stance state
        if loaded and contact is not None and not events:
            end = self._force(foot1, velocity1)
            if self._drag_pivot(foot1, velocity1):
                end = self._force(foot1, velocity1)
            if end.sliding:
                # Stick failed over this step: redo it sliding, the friction at its cap.
                sign = math.copysign(1.0, end.tangential_trial)
                integ.prepare(q, v, actuators, ground.linearize(contact, sign))
                q1, v1 = integ.advance(step)
                foot1, velocity1 = foot_state(q1, v1)
                events = self._pending_events(foot1, velocity1, clip_events)
                end = None
                if not events:
                    normal = ground.force(foot1, velocity1, self.anchor).normal_trial
                    anchor = ground.dragged_anchor(foot1, self.anchor, normal)
                    self.slip += math.hypot(
                        float(anchor[0] - self.anchor[0]), float(anchor[1] - self.anchor[1])
                    )
                    self.anchor = anchor
                    end = ground.force(foot1, velocity1, anchor)
        event = events[0] if events else None
        if events and integ.locates_events:
            best = math.inf
            for kind in events:

                def value_at(s: float, kind: str = kind) -> float:
                    return self._event_value(kind, *foot_state(*advance(s)))

                start = min(self._event_value(kind, self.foot, self.velocity), 0.0)
                end_value = self._event_value(kind, foot1, velocity1)
                root = locate_root(value_at, step, start, end_value, tolerance=EVENT_TOLERANCE)
                if root < best:
                    best, event = root, kind
            step = best
            q1, v1 = advance(step)
            foot1, velocity1 = foot_state(q1, v1)
        self.q, self.v = q1, v1
        self.foot, self.velocity = foot1, velocity1
        self.t += step
        if event is not None:
            self.change_mode(event)
            end = None
        if pushing and self.mode == FLIGHT and self.invariants is not None:
            self.invariants.start(self.t, self.q, self.v)  # the push changed them
        if self.mode != FLIGHT:
            self.contact = end if end is not None else self._force(foot1, velocity1)
        return step, event

    def change_mode(self, event: str) -> None:
        """Apply a mode change; touch-down and take-off are recorded as events."""
        foot = self.foot
        if event == "unload":
            self.mode = UNLOADED
            return
        if event == "flat":  # a pivoting foot back flat: a new stick point
            self.mode, self.anchor = LOADED, foot
            return
        if event == "take-off":
            self.mode = FLIGHT
            self.contact = None
            self.last_zmp = None
            self.recorder.events.append(ContactEvent(self.t, TAKEOFF, foot))
            self.timeline.on_event("takeoff", self.t)
            if self.invariants is not None:
                self.invariants.start(self.t, self.q, self.v)
            return
        # Touch-down or reload: the stick point is where the foot meets the loaded ground.
        self.anchor = foot
        if event == "reload":
            self.mode = LOADED
            return
        # the ground before (in flight) and after the touch-down (stance: the sole's reach)
        support = self.ground.support
        x, y = float(foot[0]), float(foot[1])
        before = support(float(self._step_start_x), y).height
        self.mode = LOADED
        depth = self.ground.penetration(foot)
        jump = abs(support(x, y).height - before)
        if self.integrator.locates_events and depth > _RISER_DEPTH and jump > 0.0:
            self.failure = self._failure("FAILURE_RISER", float(foot[0]), depth)
        self.slip = 0.0
        self.recorder.events.append(ContactEvent(self.t, TOUCHDOWN, foot))
        self.timeline.on_event("touchdown", self.t)

    def execute(self, t_end: float, stop: StopCondition | None) -> SimulationResult:
        """Run until ``t_end``, ``stop`` or a failure (the stop polled at every step)."""
        start = _time.perf_counter()
        self.recorder.begin(self.params)
        observation = self.observe()
        self.controller.reset(observation)
        period = self.sim.control_period
        events = self.recorder.events
        controller_command = self._commands(self.controller)
        command, expires_at = controller_command(observation)
        self.command_time, seen, due_at = self.t, len(events), self.t + (period or 0.0)
        while True:
            actuators = self.actuator_law(command, self.t - self.command_time)
            self.last_zmp = self.record(actuators.torque)
            failure = self.failure or self.check(actuators.torque)
            if failure is not None:
                self.failure = failure
                break
            if stop is not None:
                now, t_end = verdict(stop(observation, events), t_end)
                if now:
                    break
            if self.t >= t_end - EVENT_TOLERANCE:
                break
            # A fixed control period: steps end on the control instants; and on the instant
            # the controller's schedule expires (its phase switch).
            horizon = min(t_end, expires_at, due_at if period is not None else math.inf,
                          self.timeline.next_instant(self.t, EVENT_TOLERANCE))
            self.push = self.timeline.active(self.t, EVENT_TOLERANCE)
            self.advance(command, actuators, horizon)
            due = (
                period is None
                or self.t >= due_at - EVENT_TOLERANCE
                or self.t >= expires_at
                or len(events) != seen
            )
            if due or stop is not None:
                observation = self.observe()
            if due:
                # Every control instant, and at once after a touch-down or take-off.
                try:
                    command, expires_at = controller_command(observation)
                except PinhopError as exc:
                    # e.g. the next hop cannot be planned from where the robot landed: stop
                    # with a report and keep the log, as for a physical failure
                    self.failure = FailureReport(
                        self.t, "controller", f"the controller gave up: {exc}"
                    )
                    break
                self.command_time, seen = self.t, len(events)
                due_at = self.t + (period or 0.0)
        return self.finish(start, OracleBackend.name)

    def finish(self, start: float, backend: str) -> SimulationResult:
        """The result of the run that began at ``perf_counter() == start``."""
        wall = _time.perf_counter() - start
        meta: dict[str, Any] = {
            "backend": backend,
            "integrator": self.integrator.name,
            "control_period": self.sim.control_period,
            "dt_flight": self.sim.dt_flight,
            "dt_stance": self.sim.dt_stance,
            "steps": self.steps,
            "wall_time": wall,
            "ground": asdict(self.ground.parameters),
            "terrain": repr(self.ground.terrain),
            "t_start": self.t_start,
            "t_end": self.t,
        }
        log = self.recorder.finish(self.sim.robot.params, self.failure, meta)
        return SimulationResult(log, self.failure, wall, self.steps)


