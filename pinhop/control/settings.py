"""Settings of the hopping controller and what it records per hop."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from pinhop.control.recovery import RecoverySettings
from pinhop.control.stance_recovery import StanceWatchSettings
from pinhop.errors import ConfigurationError
from pinhop.planning.flight import FlightPlan, FlightSettings, HopObjective
from pinhop.planning.impact import ImpactMethod
from pinhop.planning.stance import StancePlan
from pinhop.validation import check_fields

#: Impact models the controller can use to predict the post-impact state.
IMPACT_METHODS = tuple(m.value for m in ImpactMethod)

#: Largest correction the foothold loop may add to a commanded step length [m]
#: (anti-windup: it is meant to trim biases of a few millimetres).
MAX_STEP_CORRECTION = 0.02


@dataclass(frozen=True)
class TrackingGains:
    """PD gains of the actuator servos and the feed-forward switch.

    Gains are ordered (ankle, knee, hip). In flight the ankle has nothing to move (massless
    foot), so only knee and hip gains matter there.

    Attributes:
        flight_kp: Stiffness in flight [N m/rad].
        flight_kd: Damping in flight [N m s/rad].
        stance_kp: Stiffness in stance [N m/rad].
        stance_kd: Damping in stance [N m s/rad].
        feedforward: Add the inverse-dynamics torque of the plan to the PD torque.
    """

    flight_kp: tuple[float, float, float] = (0.0, 400.0, 400.0)
    flight_kd: tuple[float, float, float] = (0.0, 8.0, 8.0)
    stance_kp: tuple[float, float, float] = (1500.0, 1500.0, 1500.0)
    stance_kd: tuple[float, float, float] = (40.0, 40.0, 40.0)
    feedforward: bool = True

    def __post_init__(self) -> None:
        """Reject negative or malformed gains."""
        for name in ("flight_kp", "flight_kd", "stance_kp", "stance_kd"):
            value = getattr(self, name)
            try:
                valid = len(value) == 3 and all(
                    math.isfinite(float(g)) and float(g) >= 0.0 for g in value
                )
            except (TypeError, ValueError):
                valid = False
            if not valid:
                raise ConfigurationError(
                    f"TrackingGains.{name} must be 3 finite gains >= 0 (ankle, knee, hip), "
                    f"got {value}"
                )

    def scaled(self, scale: float) -> TrackingGains:
        """These gains with every PD gain multiplied by ``scale`` (> 0)."""
        if not (isinstance(scale, int | float) and math.isfinite(scale) and scale > 0.0):
            raise ConfigurationError(f"gain scale must be a positive number, got {scale!r}")
        return dataclasses.replace(
            self,
            flight_kp=tuple(scale * g for g in self.flight_kp),  # type: ignore[arg-type]
            flight_kd=tuple(scale * g for g in self.flight_kd),  # type: ignore[arg-type]
            stance_kp=tuple(scale * g for g in self.stance_kp),  # type: ignore[arg-type]
            stance_kd=tuple(scale * g for g in self.stance_kd),  # type: ignore[arg-type]
        )

    @classmethod
    def pure_pd(cls, scale: float = 1.0) -> TrackingGains:
        """PD only (the paper's non-ideal actuators), default gains times ``scale``."""
        return dataclasses.replace(cls().scaled(scale), feedforward=False)


@dataclass(frozen=True)
class ControllerSettings:
    """Settings of :class:`HoppingController`.

    Attributes:
        gains: Servo gains and feed-forward switch.
        reference_step: Grid step of the tabulated references [s].
        truncate_ankle: Clip the ankle torque to keep the ZMP in the foot (section 3.4).
        zmp_margin: Fraction of each foot half-length the truncation allows (1 = to the edge).
        min_flight_fraction: Contacts before this fraction of T_fl are not touch-downs [-].
        impact_method: Impact model used to predict the post-impact state.
        flight_settings: Flight planner settings (``None``: converged secant update).
        touchdown_clearance: Height above the foothold at which the executed flight plan
            ends [m]. With the paper's Ydot_F^td = 0 and Yddot_F^td = -2 g the touch-down is a
            local maximum of the planned foot height, so the plan dips ~0.1 mm below the
            landing height just before T_fl while the foot still moves back at 1 m/s; a real
            ground sees that dip as an early contact up to ~9 mm ahead of the foothold
            (ERRATA, "touch-down foot motion"). The controller therefore plans each flight to
            end this far plus the dip above the foothold; the foot then meets the ground a
            fraction of a millisecond after T_fl, at the foothold.
        foothold_feedback: Gain of an outer loop on foot placement [-], 0 to disable (the
            paper's open-loop placement). The compliant ground gives the foot a small upward
            velocity as it unloads at lift-off (about -dR_y/dt / k = 15 mm/s at k = 1e6 N/m),
            which the rigid-ground planner cannot know; the robot then takes off slightly too
            fast upwards and lands a few millimetres long, hop after hop. With a gain K > 0,
            the step length commanded to the planner is corrected after every touch-down by
            ``s <- s - K (measured step - objective step)``, which removes such a constant
            bias within a few hops (an extension of the paper; disable it to compare). The
            correction saturates at ``MAX_STEP_CORRECTION`` (anti-windup).
        compensate_sinkage: In stance, move the references so that the COG follows the
            plan in the world frame although the foot sinks into the compliant ground
            (see :meth:`HoppingController._sinkage_compensation`).
        allow_infeasible: Fly hops that violate the robot's limits; by default each hop is
            checked first (:func:`pinhop.feasibility.guard.require_feasible`).
        estimate_body_mass: Estimate the body's mass from each flight flown and plan with
            it from the next touch-down on (:mod:`pinhop.control.estimation`; issue 13).
        foothold_reject: A landing this much [m] above or below the planned landing height
            is a surprise of the ground (an unknown step), not a bias: the foothold loop
            leaves its correction as it was instead of integrating that hop's step error
            (the next hop starts from the new level and needs no correction). None: every
            error integrates.
        step_correction_limit: Largest correction the foothold loop may add [m]. The
            default (20 mm) is meant for the ground's millimetre biases; a body mass 20 %
            off needs about 45 mm without the estimate (see :mod:`pinhop.control.robust`).
        landing_descent: Vertical speed [m/s] of the foot at the planned touch-down, 0 for
            the paper's tangential landing (:func:`pinhop.control.landing.descending_motion`;
            issue 13): a steep landing makes early and late contacts land near the foothold.
        late_references: Continue the flight's references past T_fl
            (:func:`pinhop.control.landing.extend_late`) instead of holding them.
        late_window: How long past T_fl the late references go on [s] before they are
            held (a longer lateness is a flight gone high, e.g. off a soft ground, not noise).
        touchdown_filter: Take the touch-down state from a fit of the flight's samples
            instead of the last one (:class:`pinhop.control.landing.TouchdownFilter`).
        sensor_delay: Known delay of the observations [s] (0: none): the touch-down
            sample is dated this much earlier, so the stance starts when the foot landed.
        measured_stance_time: Eq. (28) with the COG's measured forward speed at touch-down
            instead of the planned one (:func:`pinhop.control.landing.measured_touchdown`).
        replan_flight: Watch the COG momentum in flight and replan the rest of a pushed
            flight from the measured state to its foothold (:mod:`pinhop.control.recovery`).
        recovery_objectives: After a pushed flight, choose the next hop's velocity between
            the measured one and the objective with the feasibility evaluation.
        recovery: Tuning of the two above.
        stance_watch: Watch the stance's momentum balance with the measured ground force and
            replan the rest of a pushed stance from the measured state
            (:mod:`pinhop.control.stance_recovery`).
        stance_recovery: Tuning of ``stance_watch``.
    """

    gains: TrackingGains = field(default_factory=TrackingGains)
    reference_step: float = 2e-3
    truncate_ankle: bool = True
    zmp_margin: float = 0.95
    min_flight_fraction: float = 0.5
    impact_method: ImpactMethod | str = ImpactMethod.NEWTON_EULER
    flight_settings: FlightSettings | None = None
    touchdown_clearance: float = 3e-4
    foothold_feedback: float = 0.7
    compensate_sinkage: bool = True
    allow_infeasible: bool = False
    estimate_body_mass: bool = False
    foothold_reject: float | None = None
    step_correction_limit: float = MAX_STEP_CORRECTION
    landing_descent: float = 0.0
    late_references: bool = False
    late_window: float = 0.04
    touchdown_filter: bool = False
    sensor_delay: float = 0.0
    measured_stance_time: bool = False
    replan_flight: bool = False
    recovery_objectives: bool = False
    recovery: RecoverySettings = field(default_factory=RecoverySettings)
    stance_watch: bool = False
    stance_recovery: StanceWatchSettings = field(default_factory=StanceWatchSettings)

    def __post_init__(self) -> None:
        """Validate the numbers."""
        check_fields(self)  # types and finiteness (pinhop.validation)
        if self.foothold_reject is not None and not (
            math.isfinite(self.foothold_reject) and self.foothold_reject > 0.0
        ):
            raise ConfigurationError(
                f"foothold_reject must be None or a positive length [m], got "
                f"{self.foothold_reject}"
            )
        if not (math.isfinite(self.step_correction_limit)
                and 0.0 <= self.step_correction_limit <= 0.2):
            raise ConfigurationError(
                f"step_correction_limit must be in [0, 0.2] m, got {self.step_correction_limit}"
            )
        if not (math.isfinite(self.landing_descent) and 0.0 <= self.landing_descent <= 2.0):
            raise ConfigurationError(
                f"landing_descent must be in [0, 2] m/s, got {self.landing_descent}"
            )
        if not (math.isfinite(self.late_window) and 0.0 < self.late_window <= 0.1):
            raise ConfigurationError(f"late_window must be in (0, 0.1] s, got {self.late_window}")
        if not (math.isfinite(self.sensor_delay) and 0.0 <= self.sensor_delay <= 0.1):
            raise ConfigurationError(f"sensor_delay must be in [0, 0.1] s, got {self.sensor_delay}")
        if not (math.isfinite(self.foothold_feedback) and 0.0 <= self.foothold_feedback <= 1.5):
            raise ConfigurationError(
                f"foothold_feedback must be in [0, 1.5], got {self.foothold_feedback}"
            )
        if not (math.isfinite(self.touchdown_clearance) and 0.0 <= self.touchdown_clearance < 0.01):
            raise ConfigurationError(
                f"touchdown_clearance must be in [0, 0.01) m, got {self.touchdown_clearance}"
            )
        object.__setattr__(
            self, "impact_method", ImpactMethod.parse(self.impact_method, "impact_method")
        )
        if not (math.isfinite(self.reference_step) and 0.0 < self.reference_step <= 0.02):
            raise ConfigurationError(
                f"reference_step must be in (0, 0.02] s, got {self.reference_step}"
            )
        if not 0.0 < self.zmp_margin <= 1.0:
            raise ConfigurationError(f"zmp_margin must be in (0, 1], got {self.zmp_margin}")
        if not 0.0 <= self.min_flight_fraction < 1.0:
            raise ConfigurationError(
                f"min_flight_fraction must be in [0, 1), got {self.min_flight_fraction}"
            )


@dataclass
class HopRecord:
    """What the controller planned and saw for one hop (flight k and the stance after it).

    Attributes:
        index: Hop number k.
        objective: The hop's objectives as asked (the executed plan's own objective carries
            the touch-down clearance and the foothold correction).
        flight: Flight plan executed in flight k.
        takeoff_time: Controller time of take-off [s].
        touchdown_time: Time of the touch-down ending flight k [s], None until it happens.
        foothold: Foot position measured at that touch-down [m].
        touchdown_q: Measured configuration at touch-down.
        touchdown_v: Measured velocity just before the impact.
        predicted_v_plus: Post-impact velocity predicted by the impact model.
        stance: Stance plan after flight k, None for the last hop.
    """

    index: int
    objective: HopObjective
    flight: FlightPlan
    takeoff_time: float
    touchdown_time: float | None = None
    foothold: tuple[float, float] | None = None
    touchdown_q: np.ndarray | None = None
    touchdown_v: np.ndarray | None = None
    predicted_v_plus: np.ndarray | None = None
    stance: StancePlan | None = None
