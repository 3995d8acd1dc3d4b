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

The references are tabulated once per phase on a fine grid (:mod:`pinhop.control.tables`:
one compiled call per table, or vectorised planner calls and a batched inverse dynamics), so
a control step costs an interpolation only.
It sees the robot only through :class:`~pinhop.control.interface.Observation` and answers
with :class:`~pinhop.control.interface.JointCommand`: any physics engine can drive it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from pinhop.control.estimation import BodyMassEstimator, with_body_mass
from pinhop.control.interface import (
    CommandSchedule,
    JointCommand,
    Observation,
    ReferenceTable,
    SinkageCompensation,
    joint_positions,
    validated_zmp_window,
)
from pinhop.control.landing import (
    TouchdownFilter,
    descending_motion,
    extend_late,
    measured_touchdown,
)
from pinhop.control.recovery import PushRecovery
from pinhop.control.settings import (
    IMPACT_METHODS,
    MAX_STEP_CORRECTION,
    ControllerSettings,
    HopRecord,
    TrackingGains,
)
from pinhop.control.tables import flight_table, landing_heights, stance_table
from pinhop.errors import ConfigurationError, InfeasibleHopError
from pinhop.feasibility.guard import SelectShapes, guarded_source
from pinhop.model.robot import Robot
from pinhop.planning.flight import FlightPlan, HopObjective, plan_flight
from pinhop.planning.sequence import HopSpec
from pinhop.planning.stance import StancePlan
from pinhop.planning.touchdown import plan_touchdown

FLIGHT, STANCE = 0, 1

__all__ = [
    "FLIGHT",
    "IMPACT_METHODS",
    "MAX_STEP_CORRECTION",
    "STANCE",
    "ControllerSettings",
    "HopRecord",
    "HoppingController",
    "TrackingGains",
]


class HoppingController:
    """Plans and tracks hop after hop; implements the :class:`Controller` protocol.

    Args:
        robot: The robot (used by the planners and the inverse dynamics).
        hops: The hop specifications in order, or a callable ``k -> HopSpec | None``
            (``None`` ends the run). Hop k's flight lands on the foothold found by the
            robot's foot, and its stance leads to hop k + 1's take-off.
        settings: Controller settings.
        takeoff_foot: Foot position at the first take-off [m].
        shape_selector: Optional ``(k, spec, previous) -> spec`` choosing each hop's shapes
            (e.g. :class:`pinhop.feasibility.query.ShapeSelector` over a feasibility table).
    """

    def __init__(
        self,
        robot: Robot,
        hops: Sequence[HopSpec] | Callable[[int], HopSpec | None],
        settings: ControllerSettings | None = None,
        takeoff_foot: tuple[float, float] = (0.0, 0.0),
        shape_selector: SelectShapes | None = None,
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
        self._hop_source = guarded_source(  # shapes from a table; refuse infeasible hops
            robot, self._hop_source, shape_selector, not self.settings.allow_infeasible,
            None if callable(hops) else len(specs),
        )
        self._data = robot.create_data()
        self._nominal_robot = robot
        s = self.settings  # issue 13: push recovery (pinhop.control.recovery), off by default
        self._recovery = PushRecovery(self) if s.replan_flight or s.recovery_objectives else None
        self._estimator: BodyMassEstimator | None = None
        self._flight_seen: Observation | None = None  # the first flight observation
        self._flight_last: Observation | None = None
        self._landing_filter: TouchdownFilter | None = None  # ControllerSettings.touchdown_filter
        self._step_correction = 0.0
        #: Landing dip of the last flight flown per hop spec [m] (ControllerSettings.
        #: touchdown_clearance): the next flight of the same spec is planned once with it.
        self._landing_dips: dict[HopSpec, float] = {}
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
        self._window = validated_zmp_window(
            "HoppingController", self._zmp_window if self.settings.truncate_ankle else None
        )  # checked once: the schedules are built of checked parts (CommandSchedule.of_checked)

    # -- planning -------------------------------------------------------------------------

    def _plan_flight(self, spec: HopSpec, foot: tuple[float, float]) -> FlightPlan:
        commanded = spec.objective
        if self._step_correction != 0.0:
            commanded = dataclasses.replace(
                commanded, step_length=commanded.step_length + self._step_correction
            )

        foot_motion = descending_motion(spec.foot_motion, self.settings.landing_descent)

        def plan(objective: HopObjective) -> FlightPlan:
            return plan_flight(
                self.robot,
                objective,
                spec.takeoff,
                spec.touchdown,
                foot_motion=foot_motion,
                clearance=spec.clearance,
                settings=self.settings.flight_settings,
                takeoff_foot=foot,
            )

        clearance = self.settings.touchdown_clearance
        if clearance == 0.0:
            return plan(commanded)
        # The landing dip (the lowest planned foot height over the last quarter of the flight
        # below its landing height): that of the last flight flown for this spec, else from
        # a plan to the foothold itself. One plan per hop in steady hopping.
        dip = self._landing_dips.get(spec)
        if dip is None:
            nominal = plan(commanded)
            heights = landing_heights(nominal)
            dip = max(0.0, foot[1] + commanded.step_height - float(np.min(heights)))
        raised = dataclasses.replace(
            commanded, step_height=commanded.step_height + dip + clearance
        )
        return plan(raised)

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio ``(q, v)`` at the first planned take-off (foot at rest on the ground)."""
        q, v, _ = self._first_flight.takeoff_state_q_v_a()
        return q.copy(), v.copy()

    def _flight_references(self, plan: FlightPlan) -> ReferenceTable:
        return self._flight_table(plan)[0]

    def _flight_table(self, plan: FlightPlan) -> tuple[ReferenceTable, float]:
        """The flight's reference table, and the plan's landing dip measured on its grid."""
        s = self.settings
        return flight_table(self.robot.params, plan, s.reference_step, s.gains.feedforward)

    def _stance_references(self, plan: StancePlan) -> ReferenceTable:
        s = self.settings
        return stance_table(self.robot.params, plan, s.reference_step, s.gains.feedforward)

    def _start_flight(self, plan: FlightPlan, spec: HopSpec, time: float) -> None:
        self.phase = FLIGHT
        self._phase_start = time
        self._phase_key += 1
        self._refs, self._landing_dips[spec] = self._flight_table(plan)
        if self.settings.late_references:  # a late contact finds the leg still moving
            self._refs = extend_late(self._refs, plan, self.settings.late_window)
        if self._landing_filter is not None:
            self._landing_filter.reset()
        self.records.append(HopRecord(
                index=len(self.records), objective=spec.objective, flight=plan, takeoff_time=time
            ))

    def _touchdown(self, obs: Observation) -> None:
        record = self.records[-1]
        self._estimate_model(obs)
        q = np.array(obs.q, dtype=float)
        v = np.array(obs.v, dtype=float)
        foot = (float(obs.contact.foot[0]), float(obs.contact.foot[1]))
        time = obs.time - self.settings.sensor_delay  # when the touch-down sample was taken
        record.touchdown_time = time
        if self._landing_filter is not None:  # the state and instant of the contact
            q, v, time = self._landing_filter.estimate(
                record.flight, record.takeoff_time, time, q, v
            )
            foot = (float(q[0]), float(q[1]))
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
        if self._recovery is not None and self._recovery.pushed(self, record, q, v):
            correction = self._step_correction  # a push is not a bias either
        # anti-windup: the loop trims millimetre biases; a bad landing is not its business
        limit = self.settings.step_correction_limit
        self._step_correction = min(max(correction, -limit), limit)
        record.touchdown_q = q
        record.touchdown_v = v
        spec = self._hop_source(record.index + 1)
        self.phase = STANCE
        self._phase_start = time
        self._phase_key += 1
        if spec is None:
            self.done = True
            self._refs = None
            self._hold_table = ReferenceTable.constant(joint_positions(q))
            return
        # the foot is on the ground: plan from where it is, with its velocity removed
        q[0], q[1] = foot
        nxt = self._plan_flight(spec, foot)
        held = None
        if self.settings.gains.feedforward and self._refs is not None:
            # the flight's last feed-forward is the touch-down inverse dynamics already
            held = np.zeros(self.robot.model.nv)
            held[3:] = self._refs.tau_ff[-1, 1:]
        plan_touchdown_ = (
            measured_touchdown if self.settings.measured_stance_time else plan_touchdown
        )
        try:
            if self._recovery is not None:  # after a push: from the measured state
                touchdown, nxt = self._recovery.touchdown(self, record, q, v, spec, nxt, held)
            else:
                touchdown = plan_touchdown_(
                    self.robot, q, v, record.flight, nxt,
                    impact_method=self.settings.impact_method, require_compression=False,
                    held_torques=held,
                )
        except InfeasibleHopError as exc:
            raise InfeasibleHopError(f"stance after hop {record.index}: {exc}") from exc
        record.predicted_v_plus = touchdown.impact.v_plus
        record.stance = touchdown.stance
        self._next_flight = nxt
        self._next_spec = spec
        assert touchdown.stance is not None
        self._refs = self._stance_references(touchdown.stance)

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
        self._landing_dips = {}
        self._hold_table = None
        self._schedule = None
        self.robot, self._data = self._nominal_robot, self._nominal_robot.create_data()
        self._flight_seen = self._flight_last = None
        if self.settings.estimate_body_mass:
            self._estimator = BodyMassEstimator(self._nominal_robot)
        if self.settings.touchdown_filter:
            self._landing_filter = TouchdownFilter(
                delay=self.settings.sensor_delay, extended=self.settings.late_references,
                late_window=self.settings.late_window,
            )
        if self._recovery is not None:
            self._recovery.reset()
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
                if self._landing_filter is not None:
                    self._landing_filter.add(observation)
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
        if self._recovery is not None:  # a watched phase: replanned, expires at the next check
            watched = self._recovery.schedule(self, observation, self.phase == FLIGHT)
            if watched is not None:
                return watched
        return self._schedule_for(False, math.inf)

    def _schedule_for(self, early_contact: bool, expires_at: float) -> CommandSchedule:
        key = (self._phase_key, early_contact)
        cached = self._schedule
        if cached is not None and cached[0] == key:
            return cached[1]
        start = float(self._phase_start)
        if self.done:
            assert self._hold_table is not None
            schedule = CommandSchedule.of_checked(
                start, self._hold_table, self._gain_arrays[2], self._gain_arrays[3],
                self._window,
            )
        elif self.phase == FLIGHT:
            assert self._refs is not None
            schedule = CommandSchedule.of_checked(
                start, self._refs, self._gain_arrays[0], self._gain_arrays[1],
                expires_at=float(expires_at),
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
            schedule = CommandSchedule.of_checked(
                start, self._refs, self._gain_arrays[2], self._gain_arrays[3],
                self._window, sinkage, expires_at=start + self._refs.duration,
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
