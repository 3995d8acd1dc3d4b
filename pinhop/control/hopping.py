"""The hopping controller: phase machine, online planning at every touch-down, tracking.

The controller owns the phase state machine of the paper (flight -> touch-down -> stance ->
take-off -> flight) and plans each hop with the planners of :mod:`pinhop.planning`:

* at start-up it plans flight 0 from the take-off foothold (:meth:`initial_state` gives the
  take-off state the paper sets "manually to start the simulation");
* at each touch-down it measures the state, predicts the impact (section 3.3), plans the
  next flight from the foothold the foot actually found, and the stance (section 3.4) that
  joins the predicted post-impact state to that flight's take-off state, with T_st from
  eq. (28);
* in each phase it tracks the planned joint trajectories with PD servos plus, optionally,
  a feed-forward torque from inverse dynamics (free-floating in flight, foot fixed in
  stance). The ankle torque is truncated so that the ZMP stays in the foot (section 3.4).

The references are tabulated once per phase on a fine grid (vectorised planner calls and one
inverse-dynamics solve per grid point), so a control step costs an interpolation only.
It sees the robot only through :class:`~pinhop.control.interface.Observation` and answers
with :class:`~pinhop.control.interface.JointCommand`: any physics engine can drive it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from pinhop.control.estimation import BodyMassEstimator, with_body_mass
from pinhop.control.interface import (
    CommandSchedule,
    JointCommand,
    Observation,
    ReferenceTable,
    SinkageCompensation,
    joint_positions,
)
from pinhop.errors import ConfigurationError, InfeasibleHopError
from pinhop.model.robot import Robot
from pinhop.planning.flight import FlightPlan, FlightSettings, HopObjective, plan_flight
from pinhop.planning.impact import (
    ImpactMethod,
    compute_impact,
    post_impact_acceleration,
    touchdown_torques,
)
from pinhop.planning.sequence import HopSpec
from pinhop.planning.stance import StancePlan, plan_stance, stance_time

FLIGHT, STANCE = 0, 1

#: Impact models the controller can use to predict the post-impact state.
IMPACT_METHODS = ("newton-euler", "kkt-2d", "proximal-3d")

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
    """

    gains: TrackingGains = field(default_factory=TrackingGains)
    reference_step: float = 2e-3
    truncate_ankle: bool = True
    zmp_margin: float = 0.95
    min_flight_fraction: float = 0.5
    impact_method: ImpactMethod = "newton-euler"
    flight_settings: FlightSettings | None = None
    touchdown_clearance: float = 3e-4
    foothold_feedback: float = 0.7
    compensate_sinkage: bool = True
    estimate_body_mass: bool = False
    foothold_reject: float | None = None
    step_correction_limit: float = MAX_STEP_CORRECTION

    def __post_init__(self) -> None:
        """Validate the numbers."""
        if not (math.isfinite(self.foothold_feedback) and 0.0 <= self.foothold_feedback <= 1.5):
            raise ConfigurationError(
                f"foothold_feedback must be in [0, 1.5], got {self.foothold_feedback}"
            )
        if not (math.isfinite(self.touchdown_clearance) and 0.0 <= self.touchdown_clearance < 0.01):
            raise ConfigurationError(
                f"touchdown_clearance must be in [0, 0.01) m, got {self.touchdown_clearance}"
            )
        if self.impact_method not in IMPACT_METHODS:
            raise ConfigurationError(
                f"impact_method must be one of {IMPACT_METHODS}, got {self.impact_method!r}"
            )
        if not (math.isfinite(self.reference_step) and 0.0 < self.reference_step <= 0.02):
            raise ConfigurationError(
                f"reference_step must be in (0, 0.02] s, got {self.reference_step}"
            )
        if not 0.0 < self.zmp_margin <= 1.0:
            raise ConfigurationError(f"zmp_margin must be in (0, 1], got {self.zmp_margin}")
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


def _grid(duration: float, step: float) -> tuple[np.ndarray, float]:
    n = max(int(math.ceil(duration / step)), 2) + 1
    return np.linspace(0.0, duration, n), duration / (n - 1)


class HoppingController:
    """Plans and tracks hop after hop; implements the :class:`Controller` protocol.

    Args:
        robot: The robot (used by the planners and the inverse dynamics).
        hops: The hop specifications in order, or a callable ``k -> HopSpec | None``
            (``None`` ends the run). Hop k's flight lands on the foothold found by the
            robot's foot, and its stance leads to hop k + 1's take-off.
        settings: Controller settings.
        takeoff_foot: Foot position at the first take-off [m].
    """

    def __init__(
        self,
        robot: Robot,
        hops: Sequence[HopSpec] | Callable[[int], HopSpec | None],
        settings: ControllerSettings | None = None,
        takeoff_foot: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        """Plan the first flight (raises :class:`InfeasibleHopError` if it cannot)."""
        self.robot = robot
        self.settings = settings if settings is not None else ControllerSettings()
        if callable(hops):
            self._hop_source: Callable[[int], HopSpec | None] = hops
        else:
            specs = list(hops)
            if not specs:
                raise ConfigurationError("HoppingController needs at least one HopSpec")
            for k, spec in enumerate(specs):
                if not isinstance(spec, HopSpec):
                    raise ConfigurationError(
                        f"HoppingController: hops[{k}] must be a HopSpec, got {type(spec).__name__}"
                    )
            self._hop_source = lambda k: specs[k] if k < len(specs) else None
        self._data = robot.create_data()
        self._nominal_robot = robot
        self._estimator: BodyMassEstimator | None = None
        self._flight_seen: Observation | None = None  # the first flight observation
        self._flight_last: Observation | None = None
        self._step_correction = 0.0
        g = self.settings.gains
        self._gain_arrays = tuple(
            np.array(x, dtype=float) for x in (g.flight_kp, g.flight_kd, g.stance_kp, g.stance_kd)
        )
        for array in self._gain_arrays:
            array.flags.writeable = False
        foot = (float(takeoff_foot[0]), float(takeoff_foot[1]))
        first = self._hop_source(0)
        if first is None:
            raise ConfigurationError("the hop source gave no first hop")
        self._first_spec = first
        self._first_flight = self._plan_flight(first, foot)
        self._takeoff_foot = foot
        self.records: list[HopRecord] = []
        self.phase = FLIGHT
        self.done = False
        self._phase_start = 0.0
        self._refs: ReferenceTable | None = None
        self._next_flight: FlightPlan | None = None
        self._next_spec: HopSpec | None = None
        self._hold_table: ReferenceTable | None = None  # the shape held once done
        # the current phase (bumped at each switch) and the schedule built for it
        self._phase_key = 0
        self._schedule: tuple[tuple[int, bool], CommandSchedule] | None = None
        l_f1, l_f2 = robot.params.toe_length, robot.params.heel_length
        self._zmp_window = (-self.settings.zmp_margin * l_f2, self.settings.zmp_margin * l_f1)
        # the window travels with the command, so a backend applies it with the normal force
        # of each step; the torque bounds from the observed force serve backends that don't
        self._window = self._zmp_window if self.settings.truncate_ankle else None

    # -- planning -------------------------------------------------------------------------

    def _plan_flight(self, spec: HopSpec, foot: tuple[float, float]) -> FlightPlan:
        commanded = spec.objective
        if self._step_correction != 0.0:
            commanded = dataclasses.replace(
                commanded, step_length=commanded.step_length + self._step_correction
            )

        def plan(objective: HopObjective) -> FlightPlan:
            return plan_flight(
                self.robot,
                objective,
                spec.takeoff,
                spec.touchdown,
                foot_motion=spec.foot_motion,
                clearance=spec.clearance,
                settings=self.settings.flight_settings,
                takeoff_foot=foot,
            )

        nominal = plan(commanded)
        clearance = self.settings.touchdown_clearance
        if clearance == 0.0:
            return nominal
        # lowest planned foot height over the last quarter of the flight (the landing dip)
        times = np.linspace(0.75 * nominal.T_fl, nominal.T_fl, 64)
        landing = foot[1] + spec.objective.step_height
        dip = max(0.0, landing - float(np.min(nominal.foot(times)[1])))
        raised = dataclasses.replace(
            commanded, step_height=commanded.step_height + dip + clearance
        )
        return plan(raised)

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio ``(q, v)`` at the first planned take-off (foot at rest on the ground)."""
        q, v, _ = self._first_flight.takeoff_state_q_v_a()
        return q.copy(), v.copy()

    def _flight_references(self, plan: FlightPlan) -> ReferenceTable:
        times, step = _grid(plan.T_fl, self.settings.reference_step)
        z12, z23 = plan.joint_angles(times, 0)
        d12, d23 = plan.joint_angles(times, 1)
        a12, a23 = plan.joint_angles(times, 2)
        th3 = plan.theta3(times, 0)
        d3 = plan.theta3(times, 1)
        xf, yf = plan.foot(times, 0)
        vxf, vyf = plan.foot(times, 1)
        th1 = th3 - z23 - z12
        q_ref = np.stack([th1, z12, z23], axis=1)
        v_ref = np.stack([d3 - d23 - d12, d12, d23], axis=1)
        tau = np.zeros_like(q_ref)
        if self.settings.gains.feedforward:
            # The computed torque of the flying robot at every grid point: the per-point
            # part (M, h) from Pinocchio, the 3 x 3 base solves batched (the same algebra as
            # floating_base_inverse_dynamics, a test compares them).
            model, data = self.robot.model, self._data
            n = times.size
            c1, s1 = np.cos(th1), np.sin(th1)
            qs = np.stack([xf, yf, c1, s1, z12, z23], axis=1)
            # ankle velocity in the lower-leg frame: R(theta1)^T (xdot_F, ydot_F)
            vs = np.stack(
                [c1 * vxf + s1 * vyf, -s1 * vxf + c1 * vyf, v_ref[:, 0], d12, d23], axis=1
            )
            mass = np.empty((n, model.nv, model.nv))
            bias = np.empty((n, model.nv))
            crba, nle = pin.crba, pin.nonLinearEffects
            for i in range(n):
                mass[i] = crba(model, data, qs[i])
                bias[i] = nle(model, data, qs[i], vs[i])
            upper = np.triu(np.ones((model.nv, model.nv), dtype=bool))
            mass = np.where(upper, mass, np.swapaxes(mass, 1, 2))  # crba fills the upper half
            a_joint = np.stack([a12, a23], axis=1)
            rhs = np.einsum("nij,nj->ni", mass[:, :3, 3:], a_joint) + bias[:, :3]
            a_base = -np.linalg.solve(mass[:, :3, :3], rhs[:, :, None])[:, :, 0]
            tau[:, 1:] = (
                np.einsum("nij,nj->ni", mass[:, 3:, :3], a_base)
                + np.einsum("nij,nj->ni", mass[:, 3:, 3:], a_joint)
                + bias[:, 3:]
            )
        return ReferenceTable(plan.T_fl, step, q_ref, v_ref, tau)

    def _stance_references(self, plan: StancePlan) -> ReferenceTable:
        times, step = _grid(plan.duration, self.settings.reference_step)
        t12, t23, t1 = plan.angles(times, 0)
        d12, d23, d1 = plan.angles(times, 1)
        q_ref = np.stack([t1, t12, t23], axis=1)
        v_ref = np.stack([d1, d12, d23], axis=1)
        tau = np.zeros_like(q_ref)
        if self.settings.gains.feedforward:
            # The ankle F is the root joint's origin, so the contact Jacobian is
            # (R(theta1), 0): the stance inverse dynamics M a + h = tau + J^T R has the
            # actuated torques equal to the last three rows of RNEA (the first two give R).
            # That is stance_inverse_dynamics without its 5 x 5 solve and input checks (the
            # plan's states are finite by construction; a test compares the two).
            model, data = self.robot.model, self._data
            qs, vs, accs = plan.state(times)
            rnea = pin.rnea
            for i in range(times.size):
                tau[i] = rnea(model, data, qs[i], vs[i], accs[i])[2:5]
        return ReferenceTable(plan.duration, step, q_ref, v_ref, tau)

    def _start_flight(self, plan: FlightPlan, spec: HopSpec, time: float) -> None:
        self.phase = FLIGHT
        self._phase_start = time
        self._phase_key += 1
        self._refs = self._flight_references(plan)
        self.records.append(HopRecord(
                index=len(self.records), objective=spec.objective, flight=plan, takeoff_time=time
            ))

    def _touchdown(self, obs: Observation) -> None:
        record = self.records[-1]
        self._estimate_model(obs)
        q = np.array(obs.q, dtype=float)
        v = np.array(obs.v, dtype=float)
        foot = (float(obs.contact.foot[0]), float(obs.contact.foot[1]))
        record.touchdown_time = obs.time
        record.foothold = foot
        # outer loop on foot placement (ControllerSettings.foothold_feedback)
        start = record.flight.takeoff_foot
        objective_step = record.objective.step_length
        step_error = (foot[0] - start[0]) - objective_step
        correction = self._step_correction - self.settings.foothold_feedback * step_error
        reject = self.settings.foothold_reject
        height_error = foot[1] - (start[1] + record.objective.step_height)
        if reject is not None and abs(height_error) > reject:
            correction = self._step_correction  # the ground surprised it: not a bias
        # anti-windup: the loop trims millimetre biases; a bad landing is not its business
        limit = self.settings.step_correction_limit
        self._step_correction = min(max(correction, -limit), limit)
        record.touchdown_q = q
        record.touchdown_v = v
        spec = self._hop_source(record.index + 1)
        self.phase = STANCE
        self._phase_start = obs.time
        self._phase_key += 1
        if spec is None:
            self.done = True
            self._refs = None
            self._hold_table = ReferenceTable.constant(joint_positions(q))
            return
        # the foot is on the ground: plan from where it is, with its velocity removed
        q[0], q[1] = foot
        impact = compute_impact(
            self.robot, q, v, self.settings.impact_method, require_compression=False
        )
        record.predicted_v_plus = impact.v_plus
        q_td, v_td, a_td = record.flight.touchdown_state_q_v_a()
        tau_td = touchdown_torques(self.robot, q_td, v_td, a_td)
        a_plus = post_impact_acceleration(self.robot, q, impact.v_plus, tau_td)
        nxt = self._plan_flight(spec, foot)
        takeoff = nxt.takeoff_state_q_v_a()
        pin.centerOfMass(self.robot.model, self._data, q)
        x_cog_td = float(self._data.com[0][0])
        pin.centerOfMass(self.robot.model, self._data, takeoff[0])
        x_cog_to = float(self._data.com[0][0])
        duration = stance_time(  # eq. (28)
            x_cog_td, x_cog_to, record.objective.velocity, spec.objective.velocity
        )
        try:
            stance = plan_stance(self.robot, (q, impact.v_plus, a_plus), takeoff, duration)
        except InfeasibleHopError as exc:
            raise InfeasibleHopError(f"stance after hop {record.index}: {exc}") from exc
        record.stance = stance
        self._next_flight = nxt
        self._next_spec = spec
        self._refs = self._stance_references(stance)

    def _estimate_model(self, obs: Observation) -> None:
        """Add the flight that ends at ``obs`` to the body mass estimate and plan with it."""
        start, self._flight_seen = self._flight_seen, None
        if self._estimator is None or start is None:
            return
        # the flight's last state before the ground acts: the touch-down itself at the
        # contact event (a backend calls there), or, when the touch-down is a sample that
        # already carries load (a sampled contact sensor), the last sample in the air
        weight = self._nominal_robot.params.total_mass * self._nominal_robot.params.gravity
        last = self._flight_last
        loaded = float(obs.contact.force[1]) > 0.05 * weight
        end = last if loaded and last is not None and last is not start else obs
        self._estimator.add_flight(start.time, start.q, start.v, end.time, end.q, end.v)
        mass = self._estimator.body_mass
        if mass is not None:
            self.robot = with_body_mass(self._nominal_robot, mass)
            self._data = self.robot.create_data()

    # -- Controller protocol ---------------------------------------------------------------

    def reset(self, observation: Observation) -> None:
        """Start in flight 0 at ``observation.time`` (the robot at the planned take-off)."""
        self.records = []
        self.done = False
        self._step_correction = 0.0
        self._hold_table = None
        self._schedule = None
        self.robot, self._data = self._nominal_robot, self._nominal_robot.create_data()
        self._flight_seen = self._flight_last = None
        if self.settings.estimate_body_mass:
            self._estimator = BodyMassEstimator(self._nominal_robot)
        self._start_flight(self._first_flight, self._first_spec, observation.time)

    def schedule(self, observation: Observation) -> CommandSchedule:
        """The commands from ``observation`` on, up to the next contact event or phase end.

        Switches phase first when ``observation`` calls for it (a touch-down seen in flight
        after ``min_flight_fraction`` of it, or the end of the stance's references).
        """
        if self._refs is None and not self.done:
            self.reset(observation)
        # Phase ends as absolute times, the very numbers the schedules expire at: a backend
        # that ends a step there sees the switch at once (not one step later).
        time = observation.time
        if self.phase == FLIGHT:
            if not observation.contact.in_contact:  # the flight's ends, for the mass estimate
                if self._flight_seen is None:
                    self._flight_seen = observation
                self._flight_last = observation
            plan = self.records[-1].flight
            earliest = self._phase_start + self.settings.min_flight_fraction * plan.T_fl
            if observation.contact.in_contact:
                if time >= earliest:
                    self._touchdown(observation)
                else:
                    # a contact this early is not the touch-down: the flight references go
                    # on, and the touch-down is taken at ``earliest`` if the foot is still down
                    return self._schedule_for(True, earliest)
        elif (
            not self.done
            and self._refs is not None
            and time >= self._phase_start + self._refs.duration
        ):
            assert self._next_flight is not None
            assert self._next_spec is not None
            self._start_flight(self._next_flight, self._next_spec, observation.time)
        return self._schedule_for(False, math.inf)

    def _schedule_for(self, early_contact: bool, expires_at: float) -> CommandSchedule:
        key = (self._phase_key, early_contact)
        cached = self._schedule
        if cached is not None and cached[0] == key:
            return cached[1]
        if self.done:
            assert self._hold_table is not None
            schedule = CommandSchedule(
                self._phase_start, self._hold_table, self._gain_arrays[2],
                self._gain_arrays[3], self._window,
            )
        elif self.phase == FLIGHT:
            assert self._refs is not None
            schedule = CommandSchedule(
                self._phase_start, self._refs, self._gain_arrays[0], self._gain_arrays[1],
                expires_at=expires_at,
            )
        else:
            assert self._refs is not None
            stance = self.records[-1].stance
            assert stance is not None
            params = self.robot.params
            sinkage = (
                SinkageCompensation(stance.foothold, params.cog_lever_a, params.cog_lever_b)
                if self.settings.compensate_sinkage
                else None
            )
            schedule = CommandSchedule(
                self._phase_start, self._refs, self._gain_arrays[2], self._gain_arrays[3],
                self._window, sinkage, expires_at=self._phase_start + self._refs.duration,
            )
        self._schedule = (key, schedule)
        return schedule

    def command(self, observation: Observation) -> JointCommand:
        """Joint command for the current observation (may switch phase first)."""
        return self.schedule(observation).command(observation)

    @property
    def planned_footholds(self) -> list[tuple[float, float]]:
        """Foothold each flight so far was planned to land on [m]."""
        out = []
        for record in self.records:
            q_td = record.flight.touchdown_state_q_v_a()[0]
            out.append((float(q_td[0]), float(q_td[1])))
        return out
