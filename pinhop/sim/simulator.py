"""pinhop's own simulation backend: the robot on a compliant ground, driven by a controller.

One :class:`Simulator` runs any :class:`pinhop.control.interface.Controller`: at every
integrator step (or every ``control_period``) it builds an
:class:`~pinhop.control.interface.Observation`, asks for a
:class:`~pinhop.control.interface.JointCommand`, applies it through the servo model (PD with
interpolated references, evaluated at every step and treated implicitly) and advances the
dynamics (:mod:`pinhop.sim.integrator`) with the ground of :mod:`pinhop.sim.ground` on a
terrain of :mod:`pinhop.sim.terrain`. The flight's COG parabola and angular momentum are
kept exact (:class:`~pinhop.sim.integrator.FlightInvariants`). Each step is logged
(:mod:`pinhop.sim.log`).

Step sizes: the defaults (5e-4 s in flight, 2.5e-4 s in stance) were chosen by measurement
on the section 4.1 run: halving them moves the first footholds by at most 0.24 mm, and they
lie within 0.31 mm of a run 8x finer (1e-3 / 5e-4 s: 0.96 and 0.71 mm). A 2e-3 s flight step
moves the first foothold by 11 mm: the planned touch-down is tangential, so the touch-down
time amplifies sub-millimetre errors of the foot height. Steps also end on the instants a
:class:`~pinhop.control.interface.ScheduledController`'s schedule expires (the switch from a
stance to the next flight), so that switch is not quantised to the step grid (quantised, it
made the closed loop amplify round-off ~30x per hop). The Python loop costs about 35 us per
step plus the controller; the compiled backend (:mod:`pinhop.sim.native`) about 2 us.

Contact and the massless foot
-----------------------------
The contact point is the ankle F (the root joint's origin), so the ground force R enters as
``J_F^T R = (R(theta1)^T R, 0, 0, 0)``. The foot has no mass: in stance it passes the ankle
torque tau_A to the ground, so the robot receives ``tau[2] = tau_A`` on the lower leg, and
the moment balance of the foot about F puts the ZMP at ``x_ZMP = tau_A / R_y`` ahead of the
ankle (ERRATA, eqs. 29-30). In flight the ankle torque has no effect and is not applied.
The foot stays flat while ``-l_F2 R_y <= tau_A <= l_F1 R_y``; beyond it the foot would tip,
which the simulator reports as a failure (the controller's job is to truncate tau_A).

Phases and events
-----------------
With d the penetration (positive below the surface line) the run is in one of three modes:
flight, stance loaded (the Kelvin-Voigt force ``k d + c d_dot`` positive) and stance
unloaded (the force clipped to zero: the ground does not pull, so after a fast unloading the
foot may stay below the relaxing surface for a moment, or rebound by micrometres). A
touch-down is d rising through 0 from flight; a take-off is an unloaded foot rising
``lift_off_clearance`` (0.1 mm) above the surface, so micro-rebounds stay inside the stance
instead of chattering between phases. Both are recorded as events and split the stance
phase (log ``phase = 1``) from flight. Unloading (the force reaching zero) and reloading
change the force law inside a stance without an event. With the linearly implicit
integrator every mode change is located inside the step by the Illinois method on the step
length, to 1e-12 s, and the step restarts there: a touch-down is found where the foot meets
the surface, not one step late, and the unilateral force never pulls. The naive baseline
switches at the first step past the change.

Failures
--------
A run stops early, keeping its log, when the robot falls (COG too low above the terrain,
body tilted too far), the foot tips (ZMP outside the foot), the foot slips more than a
threshold in one stance, the foot sinks too deep, the foot strikes a step's riser, or the
state diverges (:class:`FailureCriteria`). The result then carries a
:class:`~pinhop.sim.log.FailureReport`; :meth:`SimulationResult.raise_for_failure` turns it
into a :class:`~pinhop.errors.SimulationError`.
"""

from __future__ import annotations

import ctypes
import functools
import math
import sys
import time as _time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from tqdm import tqdm

from pinhop.control.interface import (
    ContactInfo,
    Controller,
    JointCommand,
    Observation,
    wrap_angle,
)
from pinhop.errors import ConfigurationError, PinhopError, SimulationError
from pinhop.model.coordinates import check_configuration
from pinhop.model.robot import Robot
from pinhop.sim.ground import GroundModel, GroundParameters
from pinhop.sim.integrator import (
    ActuatorLaw,
    FlightInvariants,
    Integrator,
    LinearlyImplicitIntegrator,
    SemiImplicitEulerIntegrator,
    locate_root,
)
from pinhop.sim.log import (
    TAKEOFF,
    TOUCHDOWN,
    ContactEvent,
    FailureReport,
    LogRecorder,
    SimulationLog,
)
from pinhop.sim.terrain import FlatTerrain, Terrain
from pinhop.validation import check_fields, check_types

#: Default step in flight [s]: the implicit PD keeps it stable; see bench/simulate.py.
DEFAULT_DT_FLIGHT = 5.0e-4
#: Default step in stance [s] (the ground's omega ~ 290 rad/s wants omega dt well below 1).
DEFAULT_DT_STANCE = 2.5e-4
#: Step of the naive baseline [s].
BASELINE_DT = 1.0e-4
#: Period of the controller [s]; None: at every integrator step.
DEFAULT_CONTROL_PERIOD: float | None = None
#: Clearance [m] at which an unloaded foot has taken off (0.1 mm, the order of the static
#: sinkage M g / k = 0.11 mm on the default ground).
DEFAULT_LIFT_OFF_CLEARANCE = 1e-4
#: Tolerance of the event location on the step length [s].
EVENT_TOLERANCE = 1e-12
#: A located touch-down deeper than this is a jump of the terrain: the foot hit a riser [m].
_RISER_DEPTH = 1e-6
_NO_FORCE = np.zeros(2)
_NO_FORCE.flags.writeable = False
#: A speed (m/s or rad/s) no hopping motion reaches: beyond it the integration diverged.
_DIVERGED_SPEED = 1e3
_BACKENDS = ("auto", "python", "native")
_INTEGRATORS: dict[str, type[LinearlyImplicitIntegrator] | type[SemiImplicitEulerIntegrator]] = {
    "implicit": LinearlyImplicitIntegrator,
    "euler": SemiImplicitEulerIntegrator,
}

#: Contact modes of a run: flight; stance with the ground pushing; stance with the foot
#: below the surface line but the force k d + c d_dot clipped to zero (the ground relaxing).
FLIGHT, LOADED, UNLOADED = 0, 1, 2
_MODE_EVENTS = {
    FLIGHT: ("touch-down",),
    LOADED: ("unload",),
    UNLOADED: ("take-off", "reload"),
}
_PHASE_EVENTS = ("touch-down", "take-off")

StopCondition = Callable[[Observation, Sequence[ContactEvent]], "bool | float | None"]


@dataclass(frozen=True)
class FailureCriteria:
    """When a run counts as failed (each threshold with its unit; None disables a check).

    Attributes:
        min_cog_height: Lowest COG height above the terrain under it [m].
        max_body_tilt: Largest |theta3 - 90 deg| of the body [rad].
        zmp_tolerance: How far the ZMP may leave the foot [m] before the foot counts as
            tipped (the check is ``tau_A > (l_F1 + tol) R_y`` or ``tau_A < -(l_F2 + tol) R_y``,
            so any ankle torque at R_y = 0 in stance counts).
        max_slip: Largest sliding distance of the foot in one stance [m].
        max_penetration: Deepest penetration of the foot [m].
    """

    min_cog_height: float | None = 0.3
    max_body_tilt: float | None = math.radians(60.0)
    zmp_tolerance: float | None = 1e-3
    max_slip: float | None = 2e-3
    max_penetration: float | None = 0.02

    def __post_init__(self) -> None:
        """Reject wrong types and NaN (a NaN threshold would switch its check off)."""
        check_fields(self)


@dataclass(frozen=True)
class SimulationResult:
    """The outcome of :meth:`Simulator.run`.

    Attributes:
        log: Every step up to the end (or up to the failure).
        failure: Why the run stopped early, None when it ran to the end or to ``stop``.
        wall_time: Wall-clock time of the run [s].
        steps: Number of integrator steps (event steps included).
    """

    log: SimulationLog
    failure: FailureReport | None
    wall_time: float
    steps: int

    @property
    def ok(self) -> bool:
        """True when the run did not fail."""
        return self.failure is None

    @property
    def events(self) -> tuple[ContactEvent, ...]:
        """Touch-downs and take-offs in time order."""
        return self.log.events

    @property
    def simulated_time(self) -> float:
        """Simulated duration [s]."""
        return float(self.log.t[-1] - self.log.t[0]) if len(self.log) else 0.0

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.simulated_time / self.wall_time if self.wall_time > 0.0 else math.inf

    def raise_for_failure(self) -> None:
        """Raise :class:`SimulationError` with the failure report if the run failed."""
        if self.failure is not None:
            raise SimulationError(f"simulation failed at {self.failure}")


class Simulator:
    """The robot on a compliant ground and terrain, stepped by a custom integrator.

    Args:
        robot: The loaded robot (:func:`pinhop.model.robot.load_robot`).
        ground: Ground parameters (defaults documented in :mod:`pinhop.sim.ground`).
        terrain: Height profile (flat at 0 by default).
        dt: Step for both phases [s]; overrides ``dt_flight`` and ``dt_stance``.
        dt_flight: Step in flight [s].
        dt_stance: Step in stance [s].
        integrator: ``"implicit"`` (:class:`LinearlyImplicitIntegrator`, events located) or
            ``"euler"`` (the naive explicit baseline, give it ``dt = 1e-4``).
        failure: Failure criteria.
        progress: Show a tqdm bar; None shows it for runs of 5 s or more on a terminal.
        flight_projection: Keep the flight's COG parabola and angular momentum exact
            (:class:`~pinhop.sim.integrator.FlightInvariants`); only with ``"implicit"``.
        lift_off_clearance: Height above the surface [m] at which an unloaded foot counts
            as taken off. Below it the foot is still in stance (zero force): a foot that
            rebounds by micrometres after a touch-down (the Kelvin-Voigt ground can bounce
            a light leg) does not start a flight, and grazing contacts do not chatter.
        control_period: Period of the controller [s] (1 kHz by default, like the
            controllers of real robots); None calls it at every integrator step. Between
            calls the servos keep the last command, their references interpolated as
            ``q_ref + v_ref (t - t_command)``; integrator steps end on the control instants,
            and a touch-down or take-off calls the controller at once.
        backend: ``"python"`` (this module's loop), ``"native"`` (the same loop compiled,
            :mod:`pinhop.sim.native`: it needs a
            :class:`~pinhop.control.interface.ScheduledController`, the implicit integrator,
            ``control_period=None`` and a flat or step terrain) or ``"auto"`` (native when
            it can run the setup and the library is built, else python). Both give the same
            run to round-off; native is about 10x faster.
    """

    def __init__(
        self,
        robot: Robot,
        ground: GroundParameters | None = None,
        terrain: Terrain | None = None,
        dt: float | None = None,
        dt_flight: float = DEFAULT_DT_FLIGHT,
        dt_stance: float = DEFAULT_DT_STANCE,
        integrator: str = "implicit",
        failure: FailureCriteria | None = None,
        progress: bool | None = None,
        flight_projection: bool = True,
        lift_off_clearance: float = DEFAULT_LIFT_OFF_CLEARANCE,
        control_period: float | None = DEFAULT_CONTROL_PERIOD,
        backend: str = "auto",
    ) -> None:
        check_types("Simulator", robot=(robot, Robot), dt=(dt, (float, type(None))),
                    dt_flight=(dt_flight, float),
                    dt_stance=(dt_stance, float), ground=(ground, (GroundParameters, type(None))),
                    failure=(failure, (FailureCriteria, type(None))))
        if backend not in _BACKENDS:
            raise ConfigurationError(
                f"Simulator backend must be one of {list(_BACKENDS)}, got {backend!r}"
            )
        self.backend = backend
        self._native_model: Any = None
        if dt is not None:
            dt_flight = dt_stance = dt
        for name, value in (("dt_flight", dt_flight), ("dt_stance", dt_stance)):
            if not (math.isfinite(value) and 0.0 < value <= 0.05):
                raise ConfigurationError(f"Simulator {name} must be in (0, 0.05] s, got {value}")
        if integrator not in _INTEGRATORS:
            raise ConfigurationError(
                f"Simulator integrator must be one of {sorted(_INTEGRATORS)}, got {integrator!r}"
            )
        self.robot = robot
        self.ground = GroundModel(ground, terrain if terrain is not None else FlatTerrain())
        self.dt_flight = float(dt_flight)
        self.dt_stance = float(dt_stance)
        self.integrator_name = integrator
        self.failure_criteria = failure if failure is not None else FailureCriteria()
        self.progress = progress
        self.flight_projection = bool(flight_projection) and integrator == "implicit"
        if not (math.isfinite(lift_off_clearance) and 0.0 <= lift_off_clearance <= 0.01):
            raise ConfigurationError(
                f"lift_off_clearance must be in [0, 0.01] m, got {lift_off_clearance}"
            )
        self.lift_off_clearance = float(lift_off_clearance)
        if control_period is not None and not (
            math.isfinite(control_period) and 0.0 < control_period <= 0.05
        ):
            raise ConfigurationError(
                f"control_period must be None or in (0, 0.05] s, got {control_period}"
            )
        self.control_period = None if control_period is None else float(control_period)
        self._data = robot.model.createData()

    @property
    def terrain(self) -> Terrain:
        """The terrain."""
        return self.ground.terrain

    # -- contact helpers ---------------------------------------------------------------

    @staticmethod
    def foot_state(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World position and velocity of the ankle F from ``q, v``."""
        x, y, c, s, _, _ = q.tolist()
        vx, vy, _, _, _ = v.tolist()
        return np.array([x, y]), np.array([c * vx - s * vy, s * vx + c * vy])

    # -- the run -----------------------------------------------------------------------

    def run(
        self,
        controller: Controller,
        q0: np.ndarray,
        v0: np.ndarray,
        duration: float,
        stop: StopCondition | None = None,
        t0: float = 0.0,
        recorder: LogRecorder | None = None,
    ) -> SimulationResult:
        """Simulate ``controller`` from ``(q0, v0)`` for ``duration`` seconds.

        Args:
            controller: Any controller of the interface.
            q0: Initial configuration (nq,).
            v0: Initial velocity (nv,).
            duration: Simulated time [s], > 0.
            stop: Optional ``stop(observation, events)``: True ends the run normally (e.g.
                after N touch-downs); a number ends it at that time [s]. The python backend
                calls it after each logged step; the native one where it calls the
                controller (the start, each touch-down and take-off, each schedule expiry).
                A condition on the time alone should therefore answer with the end time.
            t0: Initial time [s].
            recorder: The run's :class:`~pinhop.sim.log.LogRecorder` (e.g. one with a sink
                that streams the rows to disk); a fresh one by default.

        Returns:
            The result; ``result.failure`` is set (and the log kept up to it) when the robot
            fell, the foot tipped or slipped, or the state diverged.

        Raises:
            ConfigurationError: Bad initial state or duration.
        """
        check_configuration(self.robot, q0, v0)
        if not (math.isfinite(duration) and duration > 0.0):
            raise ConfigurationError(
                f"duration must be a positive number of seconds, got {duration}"
            )
        runner = _NativeRun if self.backend_for(controller, stop) == "native" else _Run
        run = runner(self, controller, np.array(q0, dtype=float), np.array(v0, dtype=float), t0)
        if recorder is not None:
            recorder.params = recorder.params or self.robot.params
            run.recorder = recorder
        return run.execute(t0 + duration, stop)

    def backend_for(self, controller: Controller, stop: StopCondition | None = None) -> str:
        """The backend :meth:`run` uses for ``controller``: ``"python"`` or ``"native"``.

        ``"auto"`` takes the native backend only when it can run the setup, the library is
        built, and ``stop`` is None or marked :func:`event_driven` (the native backend polls
        it at contact events and controller calls only).

        Raises:
            ConfigurationError: ``backend="native"`` was asked for but cannot run this setup.
            NativeUnavailable: ``backend="native"`` was asked for and the library is missing.
        """
        from pinhop.sim import native

        if self.backend == "python":
            return "python"
        if self.backend == "native":
            native.check_supported(self, controller)
            native.load()
            return "native"
        if stop is not None and not getattr(stop, EVENT_DRIVEN, False):
            return "python"
        try:
            native.check_supported(self, controller)
        except ConfigurationError:
            return "python"
        if native.available():
            return "native"
        _warn_python_fallback(native.unavailable_reason() or "")
        return "python"

    def native_model(self) -> Any:
        """The compiled model of this simulator's robot and terrain.

        Rebuilt whenever the robot's model (gravity, inertias, placements) or the terrain
        changed since the last run.
        """
        from pinhop.sim import native

        profile = native.terrain_profile(self.ground.terrain)
        if profile is None:
            raise ConfigurationError("the native backend needs a flat or step terrain")
        key = native.model_key(self.robot.model, *profile)
        cached = self._native_model
        if cached is None or cached[0] != key:
            self._native_model = (key, native.NativeModel(self.robot.model, *profile))
        return self._native_model[1]


class _Run:
    """The mutable state of one :meth:`Simulator.run` (kept out of the Simulator)."""

    def __init__(
        self, sim: Simulator, controller: Controller, q: np.ndarray, v: np.ndarray, t0: float
    ) -> None:
        self.sim = sim
        self.model = sim.robot.model
        self.data = sim._data
        self.ground = sim.ground
        self.params = sim.robot.params
        self.criteria = sim.failure_criteria
        self.controller = controller
        self.integrator: Integrator = _INTEGRATORS[sim.integrator_name](self.model)
        self.t = float(t0)
        self.q = q
        self.v = v
        self.recorder = LogRecorder()
        self.steps = 0
        self.last_zmp: float | None = None
        self.slip = 0.0
        self.failure: FailureReport | None = None
        self.command_time = self.t
        self._step_start_x = float(q[0])
        self.anchor = np.array(q[:2], dtype=float)
        foot, velocity = Simulator.foot_state(q, v)
        self.foot, self.velocity = foot, velocity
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

    def progress_bar(self, t_end: float) -> Any:
        """A tqdm bar over the simulated time (shown for runs of 5 s or more on a terminal)."""
        duration = t_end - self.t
        show = self.sim.progress
        if show is None:
            show = duration >= 5.0 and sys.stderr.isatty()
        return tqdm(total=duration, unit="s", disable=not show, desc="simulating", leave=False)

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
            normal = float(self.contact.force[1]) if self.contact is not None else 0.0
            ankle = command.clip_ankle(raw, normal)
            if ankle != raw:
                # Clipped, the ankle torque is a constant: no PD terms in the implicit solve.
                kp_a = kd_a = 0.0
        # one array, four views: a numpy allocation costs more than the arithmetic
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
            self.t, self.q, self.v, torque, self.mode != FLIGHT, self.foot, force, zmp
        )
        return zmp

    def check(self, torque: np.ndarray) -> FailureReport | None:
        """The first failure criterion the current row violates, if any."""
        crit, q, t = self.criteria, self.q, self.t
        q0, q1, c1, s1, q4, q5 = q.tolist()
        speed = max(map(abs, self.v.tolist()))
        if not (math.isfinite(q0 + q1 + c1 + s1 + q4 + q5) and speed < _DIVERGED_SPEED):
            return FailureReport(
                t, "diverged", f"the state is no longer finite or bounded (|v| = {speed:.3g}, "
                f"limit {_DIVERGED_SPEED:.0f}): the step is too large for the integrator"
            )
        if crit.min_cog_height is not None:
            com_x, com_y, _ = pin.centerOfMass(self.model, self.data, q).tolist()
            height = com_y - self.ground.terrain.height(com_x)
            if height < crit.min_cog_height:
                return FailureReport(
                    t, "fell", f"COG {height:.3f} m above the terrain, below the "
                    f"{crit.min_cog_height:.3f} m limit"
                )
        if crit.max_body_tilt is not None:
            theta3 = math.atan2(s1, c1) + q4 + q5
            tilt = abs(wrap_angle(theta3 - 0.5 * math.pi))
            if tilt > crit.max_body_tilt:
                return FailureReport(
                    t, "fell", f"body tilted {math.degrees(tilt):.1f} deg from vertical "
                    f"(limit {math.degrees(crit.max_body_tilt):.1f} deg)"
                )
        contact = self.contact
        if contact is None:
            return None
        depth, normal = contact.penetration, contact.normal
        if crit.max_penetration is not None and depth > crit.max_penetration:
            return FailureReport(
                t, "penetration", f"foot {1e3 * depth:.1f} mm into the ground "
                f"(limit {1e3 * crit.max_penetration:.1f} mm)"
            )
        if crit.zmp_tolerance is not None:
            tau_a = float(torque[2])
            toe, heel = self.params.toe_length, self.params.heel_length
            tol = crit.zmp_tolerance
            if tau_a > (toe + tol) * normal + 1e-9 or tau_a < -(heel + tol) * normal - 1e-9:
                where = f"ZMP {tau_a / normal:+.4f} m" if normal > 0.0 else "no normal force"
                return FailureReport(
                    t, "tipped", f"ankle torque {tau_a:+.3f} N m at R_y = {normal:.2f} N: "
                    f"{where}, outside the foot [-{heel:.3f}, {toe:.3f}] m"
                )
        if crit.max_slip is not None and self.slip > crit.max_slip:
            return FailureReport(
                t, "slipped", f"foot slid {1e3 * self.slip:.2f} mm in this stance "
                f"(limit {1e3 * crit.max_slip:.2f} mm)"
            )
        return None

    def _event_value(self, kind: str, foot: np.ndarray, velocity: np.ndarray) -> float:
        """Event function of ``kind``: <= 0 before the event, > 0 after it [N or m]."""
        ground = self.ground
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
                    self.contact = self.ground.force(self.foot, self.velocity, self.anchor)

    def _substep(
        self, actuators: ActuatorLaw, step: float, clip_events: bool
    ) -> tuple[float, str | None]:
        """Advance by ``step`` or up to the first mode change; returns (time used, event)."""
        integ, ground = self.integrator, self.ground
        q, v, contact, mode = self.q, self.v, self.contact, self.mode
        self._step_start_x = float(q[0])
        loaded = mode == LOADED and contact is not None
        integ.prepare(
            q, v, actuators, ground.linearize(contact) if contact is not None and loaded else None
        )
        invariants = self.invariants if mode == FLIGHT else None
        t0 = self.t

        def advance(s: float) -> tuple[np.ndarray, np.ndarray]:
            q_s, v_s = integ.advance(s)
            if invariants is not None:
                q_s, v_s = invariants.project(t0 + s, q_s, v_s)
            return q_s, v_s

        q1, v1 = advance(step)
        foot1, velocity1 = Simulator.foot_state(q1, v1)
        events = self._pending_events(foot1, velocity1, clip_events)
        end = None  # the ground force at the end state, when it is a stance state
        if loaded and contact is not None and not events:
            end = ground.force(foot1, velocity1, self.anchor)
            if end.sliding:
                # Stick failed over this step: redo it sliding, the friction at its cap.
                sign = math.copysign(1.0, end.tangential_trial)
                integ.prepare(q, v, actuators, ground.linearize(contact, sign))
                q1, v1 = integ.advance(step)
                foot1, velocity1 = Simulator.foot_state(q1, v1)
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
                    return self._event_value(kind, *Simulator.foot_state(*advance(s)))

                start = min(self._event_value(kind, self.foot, self.velocity), 0.0)
                end_value = self._event_value(kind, foot1, velocity1)
                root = locate_root(value_at, step, start, end_value, tolerance=EVENT_TOLERANCE)
                if root < best:
                    best, event = root, kind
            step = best
            q1, v1 = advance(step)
            foot1, velocity1 = Simulator.foot_state(q1, v1)
        self.q, self.v = q1, v1
        self.foot, self.velocity = foot1, velocity1
        self.t += step
        if event is not None:
            self.change_mode(event)
            end = None
        if self.mode != FLIGHT:
            self.contact = end if end is not None else ground.force(foot1, velocity1, self.anchor)
        return step, event

    def change_mode(self, event: str) -> None:
        """Apply a mode change; touch-down and take-off are recorded as events."""
        foot = self.foot
        if event == "unload":
            self.mode = UNLOADED
            return
        if event == "take-off":
            self.mode = FLIGHT
            self.contact = None
            self.last_zmp = None
            self.recorder.events.append(ContactEvent(self.t, TAKEOFF, foot))
            if self.invariants is not None:
                self.invariants.start(self.t, self.q, self.v)
            return
        # Touch-down or reload: the stick point is where the foot meets the loaded ground.
        self.anchor = foot
        self.mode = LOADED
        if event == "reload":
            return
        depth = self.ground.penetration(foot)
        terrain = self.ground.terrain
        jump = abs(terrain.height(float(foot[0])) - terrain.height(float(self._step_start_x)))
        if self.integrator.locates_events and depth > _RISER_DEPTH and jump > 0.0:
            self.failure = FailureReport(
                self.t, "riser", f"the foot struck a riser of the terrain at x = "
                f"{foot[0]:.4f} m ({1e3 * depth:.1f} mm below the upper level)"
            )
        self.slip = 0.0
        self.recorder.events.append(ContactEvent(self.t, TOUCHDOWN, foot))

    def execute(self, t_end: float, stop: StopCondition | None) -> SimulationResult:
        """Run until ``t_end``, ``stop`` or a failure."""
        start = _time.perf_counter()
        bar = self.progress_bar(t_end)
        shown = self.t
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
                now, t_end = _stop_verdict(stop(observation, events), t_end)
                if now:
                    break
            if self.t >= t_end - EVENT_TOLERANCE:
                break
            # A fixed control period: steps end on the control instants; and on the instant
            # the controller's schedule expires (its phase switch).
            horizon = min(t_end, expires_at, due_at if period is not None else math.inf)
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
            if self.steps % 256 == 0:
                bar.update(self.t - shown)
                shown = self.t
        bar.update(self.t - shown)
        bar.close()
        return self.finish(start, "python")

    def finish(self, start: float, backend: str) -> SimulationResult:
        """The result of the run that began at ``perf_counter() == start``."""
        wall = _time.perf_counter() - start
        meta: dict[str, Any] = {
            "backend": backend,
            "integrator": self.integrator.name,
            "dt_flight": self.sim.dt_flight,
            "dt_stance": self.sim.dt_stance,
            "steps": self.steps,
            "wall_time": wall,
            "ground": asdict(self.ground.parameters),
            "terrain": repr(self.ground.terrain),
        }
        log = self.recorder.finish(self.sim.robot.params, self.failure, meta)
        return SimulationResult(log, self.failure, wall, self.steps)


#: Attribute that marks a stop condition as depending on events only (see event_driven).
EVENT_DRIVEN = "pinhop_event_driven"


def event_driven(stop: StopCondition) -> StopCondition:
    """Mark ``stop`` as a condition that can only change at contact events.

    The native backend polls a stop condition where it calls the controller (the start,
    each touch-down and take-off, each schedule expiry), not after every step; a condition
    on the time alone can still be exact by answering with the end time. ``backend="auto"``
    runs native only with an unmarked stop condition's absence or a marked one.
    """
    setattr(stop, EVENT_DRIVEN, True)
    return stop


@functools.cache
def _warn_python_fallback(reason: str) -> None:
    warnings.warn(
        f"pinhop runs the Python simulation backend (about 10x slower): {reason}",
        RuntimeWarning,
        stacklevel=4,
    )


def _check_schedule(schedule: Any, time: float) -> None:
    """Raise :class:`SimulationError` for a schedule that has expired at ``time``."""
    if schedule.expired(time):
        raise SimulationError(
            "the controller returned a schedule that has already expired "
            f"(at {schedule.expires_at:.6f} s, now {time:.6f} s)"
        )


def _stop_verdict(verdict: object, t_end: float) -> tuple[bool, float]:
    """``(stop now, end time)`` from a stop condition's answer (bool, None or a time)."""
    if verdict is None or isinstance(verdict, bool | np.bool_):
        return bool(verdict), t_end
    try:
        when = float(verdict)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(
            f"a stop condition must return a bool or a time [s], got {verdict!r}"
        ) from exc
    if math.isnan(when):
        raise ConfigurationError("a stop condition returned NaN as its end time")
    return False, min(t_end, when)


class _NativeRun(_Run):
    """A run on the compiled backend: the same state, stepped by ``fastloop.cpp``.

    The Python side keeps what is discrete: the controller (one schedule per phase), the
    events, the stop condition and the failure messages. ``stop`` is polled where the
    controller is called (each contact event and schedule expiry, and at the start), not
    after every step; it may answer with an end time instead of True.
    """

    def execute(self, t_end: float, stop: StopCondition | None) -> SimulationResult:
        """Run until ``t_end``, ``stop`` or a failure."""
        sim = self.sim
        model = sim.native_model()
        # the library keeps the run's state in the model: one run at a time per model
        with model.lock:
            return self._execute(model, t_end, stop)

    def _execute(self, model: Any, t_end: float, stop: StopCondition | None) -> SimulationResult:
        from pinhop.sim import native as N

        start = _time.perf_counter()
        sim = self.sim
        lib, handle = model.lib, model.handle
        integrator = self.integrator
        assert isinstance(integrator, LinearlyImplicitIntegrator)
        mass = float(sum(inertia.mass for inertia in self.model.inertias))
        gravity = np.asarray(self.model.gravity.linear, dtype=float)
        cfg = N.config_array(sim, integrator.inertia_floor, mass, gravity)
        lib.ph_set_config(handle, N._dptr(cfg))
        state = np.zeros(N.S_SIZE)
        state[N.S_T] = self.t
        state[N.S_Q : N.S_Q + 6] = self.q
        state[N.S_V : N.S_V + 5] = self.v
        state[N.S_MODE] = self.mode
        state[N.S_ANCHOR : N.S_ANCHOR + 2] = self.anchor
        state[N.S_STEP_START_X] = self._step_start_x
        state[N.S_LAST_ZMP] = math.nan
        invariants = self.invariants
        if invariants is not None and self.mode == FLIGHT:
            state[N.S_INV_T0] = invariants._t0
            state[N.S_INV_COM0 : N.S_INV_COM0 + 2] = invariants._com0
            state[N.S_INV_VCOM0 : N.S_INV_VCOM0 + 2] = invariants._vcom0
            state[N.S_INV_MU] = invariants._mu
        bar = self.progress_bar(t_end)
        shown = self.t
        events = self.recorder.events
        observation = self.observe()
        self.controller.reset(observation)
        schedule = self.controller.schedule(observation)  # type: ignore[attr-defined]
        _check_schedule(schedule, self.t)
        record_only = False
        end = t_end
        if stop is not None:
            record_only, end = _stop_verdict(stop(observation, events), end)
        failure_code = ctypes.c_int(0)
        recorder = self.recorder
        while True:
            recorder.reserve(1)
            buffers = recorder._buffers
            state[N.S_LOG_SIZE] = len(recorder)
            header = N.schedule_header(schedule)
            code = lib.ph_run(
                handle, N._dptr(state), N._dptr(header), N._dptr(schedule.table.rows),
                end, int(record_only),
                *N.log_pointers(buffers),
                recorder._capacity, ctypes.byref(failure_code),
            )
            recorder._size = int(state[N.S_LOG_SIZE])
            self._sync(state)
            if code == N.R_BUFFER:
                continue
            if code == N.R_ERROR:
                raise SimulationError(model.error())
            if code == N.R_FAILED:
                torque = recorder._buffers["tau"][len(recorder) - 1]
                self.failure = self.failure or self.check(torque) or FailureReport(
                    self.t, N.FAILURES.get(failure_code.value, "failed"),
                    "a failure criterion was violated (the native check; within round-off "
                    "of its threshold)",
                )
                break
            if code in (N.R_END, N.R_RECORDED):
                break
            if code == N.R_EVENT:
                foot = state[N.S_EVENT_FOOT : N.S_EVENT_FOOT + 2].copy()
                events.append(ContactEvent(float(state[N.S_EVENT_T]),
                                           int(state[N.S_EVENT_KIND]), foot))
                if state[N.S_RISER]:
                    self.failure = FailureReport(
                        self.t, "riser", f"the foot struck a riser of the terrain at x = "
                        f"{state[N.S_RISER_X]:.4f} m "
                        f"({1e3 * state[N.S_RISER_DEPTH]:.1f} mm below the upper level)"
                    )
            observation = self.observe()
            try:
                schedule = self.controller.schedule(observation)  # type: ignore[attr-defined]
                _check_schedule(schedule, self.t)
            except PinhopError as exc:
                self.failure = FailureReport(
                    self.t, "controller", f"the controller gave up: {exc}"
                )
                break
            if self.failure is not None:
                record_only = True
            elif stop is not None:
                record_only, end = _stop_verdict(stop(observation, events), end)
            bar.update(self.t - shown)
            shown = self.t
        bar.update(self.t - shown)
        bar.close()
        return self.finish(start, "native")

    def _sync(self, state: np.ndarray) -> None:
        """Take the state the library left in ``state``."""
        from pinhop.sim import native as N

        self.t = float(state[N.S_T])
        self.q = state[N.S_Q : N.S_Q + 6].copy()
        self.v = state[N.S_V : N.S_V + 5].copy()
        self.mode = int(state[N.S_MODE])
        self.anchor = state[N.S_ANCHOR : N.S_ANCHOR + 2].copy()
        self.slip = float(state[N.S_SLIP])
        self._step_start_x = float(state[N.S_STEP_START_X])
        zmp = float(state[N.S_LAST_ZMP])
        self.last_zmp = None if math.isnan(zmp) else zmp
        self.steps = int(state[N.S_STEPS])
        self.foot, self.velocity = Simulator.foot_state(self.q, self.v)
        self.contact = (
            self.ground.force(self.foot, self.velocity, self.anchor)
            if self.mode != FLIGHT
            else None
        )
