"""What a simulation backend is given and what it returns (no backend logic here).

:class:`SimulationSettings` is the whole setup of a run but the controller and the initial
state (the :class:`~pinhop.sim.simulator.Simulator` builds it), :class:`FailureCriteria`
says when a run fails, :class:`SimulationResult` is what a backend returns, and
:func:`failure_report` turns a failure code of :mod:`pinhop.sim.native.layout` with its
numbers into the report's message. Backends (:mod:`pinhop.sim.backends`) import this
module, never the simulator: the arrows run simulator -> backends -> setup.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pinhop.errors import ConfigurationError, SimulationError
from pinhop.model.robot import Robot
from pinhop.sim.disturbance import Push
from pinhop.sim.ground import GroundParameters
from pinhop.sim.log import ContactEvent, FailureReport, SimulationLog
from pinhop.sim.native.layout import ENUMS, FAILURE_KINDS
from pinhop.sim.terrain import Terrain
from pinhop.validation import check_fields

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
RISER_DEPTH = 1e-6
#: A speed (m/s or rad/s) no hopping motion reaches: beyond it the integration diverged.
DIVERGED_SPEED = 1e3
#: The integrators: the linearly implicit step with events located, and the naive baseline.
INTEGRATORS = ("implicit", "euler")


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
        check_fields(self)  # pinhop.validation


@dataclass(frozen=True)
class SimulationSettings:
    """Everything about a run but the controller and the initial state.

    Attributes:
        robot: The robot.
        ground: Ground parameters, damping resolved for the robot's mass.
        terrain: Height profile.
        dt_flight: Step in flight [s].
        dt_stance: Step in stance [s].
        integrator: ``"implicit"`` or ``"euler"``.
        failure: Failure criteria.
        progress: Show a progress bar (None: for runs of 5 s or more on a terminal).
        flight_projection: Project flights onto their ballistic invariants.
        lift_off_clearance: Height above the surface at which an unloaded foot took off [m].
        control_period: Period of the controller [s]; None: at every step.
        pushes: External forces (:mod:`pinhop.sim.disturbance`), none by default.
    """

    robot: Robot
    ground: GroundParameters
    terrain: Terrain
    dt_flight: float
    dt_stance: float
    integrator: str
    failure: FailureCriteria
    progress: bool | None
    flight_projection: bool
    lift_off_clearance: float
    control_period: float | None
    pushes: tuple[Push, ...] = ()

    @property
    def locates_events(self) -> bool:
        """True when mode changes are located inside a step (the implicit integrator)."""
        return self.integrator == "implicit"

    @property
    def integrator_label(self) -> str:
        """The integrator's name in a log's meta."""
        return "linearly-implicit" if self.integrator == "implicit" else "semi-implicit-euler"


@dataclass(frozen=True)
class SimulationResult:
    """The outcome of a run.

    Attributes:
        log: Every step up to the end (or up to the failure); rows empty when the recorder
            streamed them to a sink.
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
        if len(self.log):
            return float(self.log.t[-1] - self.log.t[0])
        meta = self.log.meta  # rows streamed to a sink
        if "t_start" in meta and "t_end" in meta:
            return float(meta["t_end"] - meta["t_start"])
        return 0.0

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.simulated_time / self.wall_time if self.wall_time > 0.0 else math.inf

    def raise_for_failure(self) -> None:
        """Raise :class:`SimulationError` with the failure report if the run failed."""
        if self.failure is not None:
            raise SimulationError(f"simulation failed at {self.failure}")


def failure_report(
    code: int, values: np.ndarray | tuple[float, ...], time: float, settings: SimulationSettings
) -> FailureReport:
    """The report of failure ``code`` (a ``FAILURE_*`` of the layout) with its numbers."""
    crit = settings.failure
    kind = FAILURE_KINDS.get(int(code), "failed")
    a, b = float(values[0]), float(values[1])
    if code == ENUMS["FAILURE_DIVERGED"]:
        reason = (f"the state is no longer finite or bounded (|v| = {a:.3g}, limit "
                  f"{DIVERGED_SPEED:.0f}): the step is too large for the integrator")
    elif code == ENUMS["FAILURE_LOW_COG"]:
        reason = (f"COG {a:.3f} m above the terrain, below the {crit.min_cog_height:.3f} m "
                  "limit")
    elif code == ENUMS["FAILURE_TILT"]:
        limit = math.degrees(crit.max_body_tilt or 0.0)
        reason = f"body tilted {math.degrees(a):.1f} deg from vertical (limit {limit:.1f} deg)"
    elif code == ENUMS["FAILURE_PENETRATION"]:
        reason = (f"foot {1e3 * a:.1f} mm into the ground (limit "
                  f"{1e3 * (crit.max_penetration or 0.0):.1f} mm)")
    elif code == ENUMS["FAILURE_TIPPED"]:
        params = settings.robot.params
        where = f"ZMP {a / b:+.4f} m" if b > 0.0 else "no normal force"
        reason = (f"ankle torque {a:+.3f} N m at R_y = {b:.2f} N: {where}, outside the foot "
                  f"[-{params.heel_length:.3f}, {params.toe_length:.3f}] m")
    elif code == ENUMS["FAILURE_ROLLED"]:
        reason = (f"the foot rotated {math.degrees(a):+.1f} deg about the end of its support "
                  f"at x = {b:.4f} m, y = {float(values[2]):.4f} m (an edge, the toe or the heel)")
    elif code == ENUMS["FAILURE_SLIPPED"]:
        reason = (f"foot slid {1e3 * a:.2f} mm in this stance (limit "
                  f"{1e3 * (crit.max_slip or 0.0):.2f} mm)")
    elif code == ENUMS["FAILURE_RISER"]:
        reason = (f"the foot struck a riser of the terrain at x = {a:.4f} m "
                  f"({1e3 * b:.1f} mm below the upper level)")
    else:
        reason = f"failure code {code}"
    return FailureReport(float(time), kind, reason)


#: Limits at or above this are Pinocchio's "unset" (the largest double): no limit.
_UNSET_LIMIT = 1e300


def drive_limits(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """Torque and speed limits of (ankle, knee, hip) from the URDF (inf: none).

    The knee's and hip's are the URDF's ``effort`` and ``velocity`` (Pinocchio's
    ``effortLimit`` and ``velocityLimit`` of v[3], v[4]). An infinite limit, or Pinocchio's
    "unset" value (the largest double, for a joint without a ``<limit>``), means none; an
    effort of 0 is a drive that gives no torque (the robot cannot hop), and a speed limit of
    0 one that cannot drive at all. The ankle's torque is the ground's and is never limited.

    Raises:
        ConfigurationError: A limit is negative or NaN.
    """
    effort = np.full(3, math.inf)
    speed = np.full(3, math.inf)
    for joint, dof in ((1, 3), (2, 4)):
        for label, values, out in (("effort", model.effortLimit, effort),
                                   ("velocity", model.velocityLimit, speed)):
            value = float(values[dof])
            if not value >= 0.0:
                raise ConfigurationError(
                    f"URDF joint '{model.names[joint + 1]}': {label} limit must be >= 0, "
                    f"got {value}"
                )
            out[joint] = math.inf if value >= _UNSET_LIMIT else value
    return effort, speed
