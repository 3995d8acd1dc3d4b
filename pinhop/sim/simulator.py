"""pinhop's simulator: the robot on a compliant ground, driven by a controller.

One :class:`Simulator` runs any :class:`pinhop.control.interface.Controller`: at every
integrator step (or every ``control_period``) the controller's command (a
:class:`~pinhop.control.interface.JointCommand`, or a whole
:class:`~pinhop.control.interface.CommandSchedule` of a
:class:`~pinhop.control.interface.ScheduledController`) is applied through the servo model
(PD with interpolated references, evaluated at every step and treated implicitly, limited
by the drives' torque-speed line from the URDF's ``effort`` and ``velocity``) and the
dynamics advance with the ground of :mod:`pinhop.sim.ground` on a terrain of
:mod:`pinhop.sim.terrain`. The flight's COG parabola and angular momentum are kept exact.
Each step is logged (:mod:`pinhop.sim.log`).

The physics exists once, compiled (``pinhop/sim/native/src/``, bound by
:mod:`pinhop.sim.native`) and run by a backend of :mod:`pinhop.sim.backends`: the compiled
one, which calls back into Python at the discrete instants only. Its slow pure-Python
oracle lives in ``tests/sim/oracle/`` (the tests compare both primitive by primitive).

Drive limits
------------
The knee and hip drives saturate: with ``E`` the URDF ``effort`` and ``w_max`` its
``velocity``, the torque available in the driving direction (torque and joint rate of one
sign) falls linearly from ``E`` at rest to 0 at ``w_max``; braking, ``E`` is available at
any speed. A saturated torque is held constant over the step (no PD terms in the implicit
solve), as a clipped ankle torque is, and the log's ``saturated`` flags the row.

Step sizes: the defaults (5e-4 s in flight, 2.5e-4 s in stance) were chosen by measurement
on the section 4.1 run: halving them moves the first footholds by at most 0.24 mm, and they
lie within 0.31 mm of a run 8x finer (1e-3 / 5e-4 s: 0.96 and 0.71 mm). A 2e-3 s flight step
moves the first foothold by 11 mm: the planned touch-down is tangential, so the touch-down
time amplifies sub-millimetre errors of the foot height. Steps also end on the instants a
:class:`~pinhop.control.interface.ScheduledController`'s schedule expires (the switch from a
stance to the next flight), so that switch is not quantised to the step grid (quantised, it
made the closed loop amplify round-off ~30x per hop). A step costs about 1.3 us compiled
(CPU time over the section 4.1 run, 9,100 instructions by callgrind; 2.0 us before the step's
trimmed ABA, the cheap low-COG check and -O3); a controller without schedules adds its own
cost and about 8 us of binding per call
(measured: 9.7 us per step with a constant command, against 51 us on the former Python
loop).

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

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from pinhop.control.interface import Controller
from pinhop.errors import ConfigurationError
from pinhop.model.coordinates import check_configuration
from pinhop.model.robot import Robot
from pinhop.sim.backends import Backend
from pinhop.sim.backends.compiled import CompiledBackend
from pinhop.sim.disturbance import Push, pushes_tuple
from pinhop.sim.ground import GroundParameters
from pinhop.sim.log import LogRecorder
from pinhop.sim.setup import (
    BASELINE_DT,
    DEFAULT_CONTROL_PERIOD,
    DEFAULT_DT_FLIGHT,
    DEFAULT_DT_STANCE,
    DEFAULT_LIFT_OFF_CLEARANCE,
    EVENT_TOLERANCE,
    INTEGRATORS,
    FailureCriteria,
    SimulationResult,
    SimulationSettings,
)
from pinhop.sim.stop import StopCondition, as_stop_condition, event_driven
from pinhop.sim.terrain import FlatTerrain, Terrain
from pinhop.validation import check_types

__all__ = [
    "BASELINE_DT", "DEFAULT_CONTROL_PERIOD", "DEFAULT_DT_FLIGHT", "DEFAULT_DT_STANCE",
    "DEFAULT_LIFT_OFF_CLEARANCE", "EVENT_TOLERANCE", "FailureCriteria", "SimulationResult",
    "Simulator", "StopCondition", "event_driven",
]

#: The one compiled backend (its compiled models are cached across simulators).
COMPILED = CompiledBackend()
#: Backend names: ``auto`` and the names of the former backends all run the compiled one.
_BACKEND_NAMES = ("auto", "compiled", "native", "python")


class Simulator:
    """The robot on a compliant ground and terrain.

    Args:
        robot: The loaded robot (:func:`pinhop.model.robot.load_robot`).
        ground: Ground parameters (defaults documented in :mod:`pinhop.sim.ground`; an unset
            damping is critical for this robot's mass).
        terrain: Height profile (flat at 0 by default).
        dt: Step for both phases [s]; overrides ``dt_flight`` and ``dt_stance``.
        dt_flight: Step in flight [s].
        dt_stance: Step in stance [s].
        integrator: ``"implicit"`` (the linearly implicit step, events located) or
            ``"euler"`` (the naive explicit baseline, give it ``dt = 1e-4``).
        failure: Failure criteria.
        progress: Show a tqdm bar; None shows it for runs of 5 s or more on a terminal.
        flight_projection: Keep the flight's COG parabola and angular momentum exact; only
            with ``"implicit"``.
        lift_off_clearance: Height above the surface [m] at which an unloaded foot counts
            as taken off. Below it the foot is still in stance (zero force): a foot that
            rebounds by micrometres after a touch-down (the Kelvin-Voigt ground can bounce
            a light leg) does not start a flight, and grazing contacts do not chatter.
        control_period: Period of the controller [s]; None calls it at every integrator
            step. Between calls the servos keep the last command, their references
            interpolated as ``q_ref + v_ref (t - t_command)``; integrator steps end on the
            control instants, and a touch-down or take-off calls the controller at once.
        backend: A :class:`~pinhop.sim.backends.Backend`, or a name: ``"compiled"`` (the
            one implementation, :mod:`pinhop.sim.backends.compiled`), ``"auto"`` (the
            same), or ``"native"`` / ``"python"``, the names of the two former backends,
            accepted as aliases of the compiled one.
        pushes: External forces on the robot at chosen times or phases
            (:class:`~pinhop.sim.disturbance.Push`).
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
        backend: str | Backend = "auto",
        pushes: Sequence[Push] | None = None,
    ) -> None:
        check_types("Simulator", robot=(robot, Robot), dt=(dt, (float, type(None))),
                    dt_flight=(dt_flight, float), dt_stance=(dt_stance, float),
                    ground=(ground, (GroundParameters, type(None))),
                    failure=(failure, (FailureCriteria, type(None))))
        if isinstance(backend, str):
            if backend not in _BACKEND_NAMES:
                raise ConfigurationError(
                    f"Simulator backend must be one of {list(_BACKEND_NAMES)} or a Backend, "
                    f"got {backend!r}"
                )
            self.backend: Backend = COMPILED
        elif isinstance(backend, Backend):
            self.backend = backend
        else:
            raise ConfigurationError(f"Simulator backend must be a name or a Backend, got "
                                     f"{backend!r}")
        if dt is not None:
            dt_flight = dt_stance = dt
        for name, value in (("dt_flight", dt_flight), ("dt_stance", dt_stance)):
            if not (math.isfinite(value) and 0.0 < value <= 0.05):
                raise ConfigurationError(f"Simulator {name} must be in (0, 0.05] s, got {value}")
        if integrator not in INTEGRATORS:
            raise ConfigurationError(
                f"Simulator integrator must be one of {sorted(INTEGRATORS)}, got {integrator!r}"
            )
        self.robot = robot
        #: The robot's total mass [kg] (the ground's default damping is critical for it).
        self.mass = float(pin.computeTotalMass(robot.model))
        self.ground = (ground if ground is not None else GroundParameters()).for_mass(self.mass)
        self.terrain: Terrain = terrain if terrain is not None else FlatTerrain()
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
        self.pushes = pushes_tuple(pushes)

    def settings(self) -> SimulationSettings:
        """The setup a backend runs (a snapshot of this simulator's attributes)."""
        return SimulationSettings(
            robot=self.robot,
            ground=self.ground,
            terrain=self.terrain,
            dt_flight=self.dt_flight,
            dt_stance=self.dt_stance,
            integrator=self.integrator_name,
            failure=self.failure_criteria,
            progress=self.progress,
            flight_projection=self.flight_projection,
            lift_off_clearance=self.lift_off_clearance,
            control_period=self.control_period,
            pushes=self.pushes,
        )

    @staticmethod
    def foot_state(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World position and velocity of the ankle F from ``q, v``."""
        x, y, c, s, _, _ = q.tolist()
        vx, vy, _, _, _ = v.tolist()
        return np.array([x, y]), np.array([c * vx - s * vy, s * vx + c * vy])

    def supports(self, controller: Controller) -> str | None:
        """Why this simulator's backend cannot run ``controller`` (None when it can)."""
        return self.backend.supports(self.settings(), controller)

    def backend_for(self, controller: Controller, stop: object = None) -> str:
        """The name of the backend :meth:`run` uses for ``controller``.

        Raises:
            ConfigurationError: The backend cannot run this setup (the message says why).
        """
        reason = self.supports(controller)
        if reason is not None:
            raise ConfigurationError(f"backend {self.backend.name!r} cannot run this: {reason}")
        return self.backend.name

    def run(
        self,
        controller: Controller,
        q0: np.ndarray,
        v0: np.ndarray,
        duration: float,
        stop: StopCondition | Any = None,
        t0: float = 0.0,
        recorder: LogRecorder | None = None,
    ) -> SimulationResult:
        """Simulate ``controller`` from ``(q0, v0)`` for ``duration`` seconds.

        Args:
            controller: Any controller of the interface.
            q0: Initial configuration (nq,).
            v0: Initial velocity (nv,).
            duration: Simulated time [s], > 0.
            stop: Optional :class:`~pinhop.sim.stop.StopCondition` (or a plain callable,
                polled at every step): True ends the run normally (e.g. after N
                touch-downs); a number ends it at that time [s]. Its ``polling`` says
                where it is asked (:mod:`pinhop.sim.stop`).
            t0: Initial time [s].
            recorder: The log recorder (e.g. one streaming to a sink); a fresh one by
                default.

        Returns:
            The result; ``result.failure`` is set (and the log kept up to it) when the robot
            fell, the foot tipped or slipped, or the state diverged.

        Raises:
            ConfigurationError: Bad initial state or duration, or a setup the backend cannot
                run.
        """
        check_configuration(self.robot, q0, v0)
        if not (math.isfinite(duration) and duration > 0.0):
            raise ConfigurationError(
                f"duration must be a positive number of seconds, got {duration}"
            )
        condition = as_stop_condition(stop)
        settings = self.settings()
        reason = self.backend.supports(settings, controller)
        if reason is not None:
            raise ConfigurationError(f"backend {self.backend.name!r} cannot run this: {reason}")
        return self.backend.run(
            settings, controller, np.array(q0, dtype=float), np.array(v0, dtype=float),
            float(t0), float(t0) + duration, condition,
            recorder if recorder is not None else LogRecorder(),
        )
