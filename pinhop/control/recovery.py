"""Push recovery for the hopping controller (issue 13): watch, replan, choose the next hop.

Two additions, each a switch of :class:`~pinhop.control.settings.ControllerSettings` (both
off by default, so the paper's runs are unchanged), sharing :class:`RecoverySettings`:

* ``replan_flight``: in flight the controller asks for a schedule that expires every
  ``check_period`` and compares the measured COG velocity and angular momentum about the
  COG with the plan's (eqs. 7-9: in a free flight they change only under an external
  force). When they leave the plan by more than the tolerances, the rest of the flight is
  replanned from the measured state (:func:`pinhop.control.replan.plan_remainder`). Its
  foothold is chosen: from the hop's own one outwards in the direction the COG velocity
  left the plan, the first whose stance (eq. 28 from the predicted touch-down, with the
  measured forward COG velocity, to the next hop's take-off) keeps its margins of ZMP,
  friction and normal force by inverse dynamics (:func:`stance_margin`); a robot pushed
  forward steps further and brakes in the stance, as a Raibert hopper places its foot
  ahead of a COG that is too fast. At the touch-down eq. (28) uses the measured forward
  COG velocity instead of the plan's nu, and the foothold loop does not integrate the
  pushed hop's error (a push is not a bias of the ground).
* ``recovery_objectives``: at the touch-down after a disturbed flight (replanned, or landing
  with a forward COG velocity off its nu), the next flight's velocity is chosen between the
  objective and the measured one, the closest to the objective whose stance keeps its
  margins and after which the objective's hop is feasible again
  (:func:`pinhop.feasibility.guard.check_hop`); the step length and height stay the
  objective's, so the robot steps on its footholds while its speed comes back.

A push in the stance is met by both: the flight after it takes off off its plan, the watch
replans it from the measured state, and its touch-down picks the next hop.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from pinhop.control.landing import continue_table, landing_speed, rate_scale
from pinhop.control.replan import (
    FlightRemainder,
    FlightState,
    LandingRequest,
    measure_flight,
    plan_remainder,
)
from pinhop.control.schedule import CommandSchedule, ReferenceTable
from pinhop.errors import ConfigurationError, InfeasibleHopError, PinhopError
from pinhop.feasibility.guard import check_hop
from pinhop.model.robot import Robot
from pinhop.planning.flight import FlightPlan
from pinhop.planning.limits import DEFAULT_FRICTION, check_stance_limits
from pinhop.planning.stance import StancePlan
from pinhop.planning.touchdown import Touchdown, plan_touchdown
from pinhop.validation import check_fields

if TYPE_CHECKING:
    from pinhop.control.observation import Observation
    from pinhop.planning.sequence import HopSpec

#: The controller and its hop records, as this module sees them: it is called by
#: :class:`pinhop.control.hopping.HoppingController` (and works on its state), which it
#: cannot import (settings -> recovery -> hopping -> settings would be a cycle).
HoppingController = Any
HopRecord = Any


#: One sample this many tolerances off the plan is a push without averaging.
CLEAR_PUSH = 3.0
#: Fraction of the tolerances that triggers another replan of a flight already replanned.
FOLLOW_UP = 0.3
#: For this long after a push is first seen [s] (a 10 ms push, and the window).
FOLLOW_UP_TIME = 0.015
#: Samples of a recovery stance's limit check (the margins move < 1e-3 from 41 to 201).
STANCE_SAMPLES = 31


def measured_speed(velocity: float) -> float:
    """A measured forward COG speed for eq. (28) [m/s], kept above 1 mm/s.

    A robot pushed to a stop still gets a finite stance time.
    """
    return max(float(velocity), 1e-3)


@dataclass(frozen=True)
class RecoverySettings:
    """Tuning of the push recovery (used when one of its switches is on).

    Attributes:
        check_period: Time between two checks of the measured state [s]: the schedule of
            a watched phase expires this often (each expiry is a call back from a compiled
            backend into Python).
        window: The measured momentum is averaged over this long a window before it is
            compared with the plan [s] (at least two checks; a push lasts ~10 ms).
        velocity_tolerance: COG velocity off the plan that counts as a push [m/s].
        momentum_tolerance: Angular momentum about the COG off the plan that counts as a
            push [kg m^2/s]. Both sit above what a model error or noisy sensors look like,
            averaged over ``window``: with the nominal model, the momentum of a robot whose
            body COM is 1 cm off leaves the plan by up to 0.03 m/s and 0.07 kg m^2/s in a
            flight; issue 13's sensor noise and 2 ms delay by up to 0.08 m/s and 0.2
            kg m^2/s. And below what a push does: 6 N s on the body in flight changes them
            by 0.5 m/s and ~1 kg m^2/s; 3 N s early or late in the stance puts the next
            take-off 0.1-0.24 m/s and 0.23-0.6 kg m^2/s off (a push mid-stance much less,
            and the stance absorbs it).
        min_remaining: No flight replanning with less than this left to the touch-down [s]
            (the servos could not follow a new plan in time).
        max_swing: Largest change of the touch-down hip angle a replanned flight may make
            to land on its foothold [rad].
        velocity_candidates: Number of forward velocities tried between the measured one
            and the objective for the next hop (``recovery_objectives``).
        stance_margin: Relative margin (of the foot's half-lengths and the friction
            coefficient) a planned recovery stance must keep to be taken at once [-].
        foothold_step: Spacing of the footholds a replanned flight tries [m].
        foothold_candidates: Footholds tried beyond the hop's own one.
        takeoff_errors: A flight that leaves its plan with its forward COG velocity within
            ``velocity_tolerance`` (its vertical velocity or angular momentum off: a soft
            ground's take-off, MuJoCo's default contact sends the COG up 0.06 - 0.10 m/s
            faster than planned) is replanned to the hop's own foothold only, and not
            counted as pushed (the foothold loop learns its step, the next hop is the
            objective's). Off: such a flight is a push like any other.
        takeoff_check: When > 0 [s]: this long after the take-off, the COG velocity and
            angular momentum averaged over the flight so far (the samples dated by the
            known ``sensor_delay``) are compared with the plan once; a vertical velocity
            off by more than ``takeoff_tolerance`` [m/s] with the forward one on plan
            replans the flight to its own foothold from the averaged state, so a soft
            ground's fast take-off lands when the COG does, not 15 - 18 ms after T_fl.
    """

    check_period: float = 2e-3
    window: float = 4e-3
    velocity_tolerance: float = 0.1
    momentum_tolerance: float = 0.25
    min_remaining: float = 0.008
    max_swing: float = 0.35
    velocity_candidates: int = 5
    stance_margin: float = 0.3
    foothold_step: float = 0.025
    foothold_candidates: int = 8
    takeoff_errors: bool = False
    takeoff_check: float = 0.0
    takeoff_tolerance: float = 0.03

    def __post_init__(self) -> None:
        """Validate the numbers."""
        check_fields(self)
        for name, low, high in (("check_period", 1e-4, 0.1), ("window", 0.0, 0.05),
                                ("velocity_tolerance", 1e-4, 1.0),
                                ("momentum_tolerance", 1e-4, 1.0), ("min_remaining", 0.0, 0.2),
                                ("max_swing", 0.0, 1.0)):
            value = getattr(self, name)
            if not low <= value <= high:
                raise ConfigurationError(
                    f"RecoverySettings.{name} must be in [{low:g}, {high:g}], got {value}")
        if not (0.0 < self.foothold_step <= 0.1 and 0 <= self.foothold_candidates <= 50):
            raise ConfigurationError(
                "RecoverySettings: foothold_step must be in (0, 0.1] m and foothold_candidates "
                f"in [0, 50], got {self.foothold_step}, {self.foothold_candidates}")
        if not (0.0 <= self.takeoff_check <= 0.2 and 1e-4 <= self.takeoff_tolerance <= 1.0):
            raise ConfigurationError(
                "RecoverySettings: takeoff_check must be in [0, 0.2] s and takeoff_tolerance "
                f"in [1e-4, 1] m/s, got {self.takeoff_check}, {self.takeoff_tolerance}")
        if not 1 <= self.velocity_candidates <= 50:
            raise ConfigurationError("RecoverySettings.velocity_candidates must be in [1, 50], "
                                     f"got {self.velocity_candidates}")


def _grid(duration: float, step: float) -> tuple[np.ndarray, float]:
    """The controller's reference grid of a phase (as in :mod:`pinhop.control.hopping`)."""
    n = max(int(math.ceil(duration / step)), 2) + 1
    return np.linspace(0.0, duration, n), duration / (n - 1)


def _table_acceleration(table: ReferenceTable, t: float) -> tuple[float, float]:
    """Knee and hip reference accelerations of ``table`` at phase time ``t`` (differenced)."""
    v = table.v_ref
    i = min(max(int(t / table.step), 0), v.shape[0] - 2)
    a = (v[i + 1] - v[i]) / table.step
    return float(a[1]), float(a[2])


class PushRecovery:
    """The watch and the replanning of :class:`~pinhop.control.hopping.HoppingController`.

    The controller owns one when a recovery switch is on, calls :meth:`schedule` on every
    observation (after its own phase switches) and :meth:`touchdown` to plan the stance.
    """

    def __init__(self, controller: HoppingController) -> None:
        self.settings = controller.settings.recovery
        self.flight = controller.settings.replan_flight
        self.objectives = controller.settings.recovery_objectives
        self.reset()

    def reset(self) -> None:
        """Forget the run (a controller reset)."""
        self._record: HopRecord | None = None
        self._remainder: FlightRemainder | None = None
        self._window: list[tuple[float, float, float, float]] = []
        self._pushed_at = -math.inf
        #: The take-off check's sums (count, Xdot_G, Ydot_G at take-off, mu_G) while open.
        self._takeoff: list[float] | None = None
        #: Hops whose flight was replanned or left its plan (their steps are the push's).
        self.disturbed: set[int] = set()
        #: Per hop: the number of flight replans (for reports and tests).
        self.replans: dict[int, int] = {}
        #: Hops whose take-off may be off its plan (a pushed or a recovery stance before):
        #: their flight is watched at the follow-up tolerance from its start (set by
        #: pinhop.control.stance_recovery).
        self.watched_takeoffs: set[int] = set()

    # -- the watch -------------------------------------------------------------------------

    def schedule(self, ctrl: HoppingController, obs: Observation,
                 in_flight: bool) -> CommandSchedule | None:
        """The controller's schedule, replanned if needed, expiring at the next check."""
        if ctrl.done or ctrl._refs is None:
            return None
        if in_flight and self.flight and not obs.contact.in_contact:
            self._watch_flight(ctrl, obs)
        else:
            return None
        base = ctrl._schedule_for(False, math.inf)
        return CommandSchedule(base.start, base.table, base.kp, base.kd, base.zmp_window,
                               base.sinkage,
                               min(base.expires_at, obs.time + self.settings.check_period))

    def _off(self, measured: tuple[float, float, float],
             expected: tuple[float, float, float]) -> float:
        """How far the momentum left the plan, in tolerances (> 1: a push)."""
        s = self.settings
        return max(abs(measured[0] - expected[0]) / s.velocity_tolerance,
                   abs(measured[1] - expected[1]) / s.velocity_tolerance,
                   abs(measured[2] - expected[2]) / s.momentum_tolerance)

    def _watch_flight(self, ctrl: HoppingController, obs: Observation) -> None:
        record = ctrl.records[-1]
        if record is not self._record:
            self._record, self._remainder, self._window = record, None, []
            self._pushed_at = 0.0 if record.index in self.watched_takeoffs else -math.inf
            self._takeoff = [0.0, 0.0, 0.0, 0.0]
        if self._takeoff is not None and self._check_takeoff(ctrl, record, obs):
            return
        plan = record.flight
        tau = obs.time - ctrl._phase_start
        params = ctrl.robot.params
        g = params.gravity
        state = measure_flight(params, obs.q, obs.v, tau)
        # the ballistic invariants (eqs. 7-9), averaged over the last few milliseconds: a
        # push lasts ~10 ms, sensor noise is independent from sample to sample
        self._window = [w for w in self._window if w[0] > tau - self.settings.window]
        self._window.append((tau, state.cog_velocity[0], state.cog_velocity[1] + g * tau,
                             state.mu_G))
        if self._remainder is not None:
            expected = self._remainder.expected(tau)
            end = self._remainder.touchdown_time
        else:
            expected = (plan.objective.velocity, plan.Ydot_G_to - g * tau, plan.mu_G)
            end = plan.T_fl
        vx, vy_to, mu = (float(np.mean([w[i] for w in self._window])) for i in (1, 2, 3))
        off = self._off((vx, vy_to - g * tau, mu), expected) if len(self._window) > 1 else 0.0
        # a sample this far off needs no average: a push (noise stays within ~1 tolerance)
        off = max(off, self._off((*state.cog_velocity, state.mu_G), expected) / CLEAR_PUSH)
        # once pushed, the rest of the push (it lasts ~10 ms) is followed more closely
        limit = FOLLOW_UP if tau - self._pushed_at < FOLLOW_UP_TIME else 1.0
        if off > limit and end - tau > self.settings.min_remaining:
            # the forward COG velocity on its plan: a take-off error (takeoff_errors)
            takeoff = (self.settings.takeoff_errors and record.index not in self.disturbed
                       and abs(vx - expected[0]) <= self.settings.velocity_tolerance)
            if record.index not in self.disturbed and not takeoff:
                self.disturbed.add(record.index)
                self._pushed_at = tau
            if takeoff:
                self._replan_flight(ctrl, record, state, takeoff=True)
            else:
                self._replan_flight(ctrl, record, state)
            self._window = self._window[-1:]  # the new plan's invariants start here

    def _check_takeoff(self, ctrl: HoppingController, record: HopRecord,
                       obs: Observation) -> bool:
        """Add ``obs`` to the take-off average; replan once it says so (``takeoff_check``)."""
        s = self.settings
        if s.takeoff_check <= 0.0 or self._remainder is not None or self._takeoff is None:
            self._takeoff = None
            return False
        params, plan = ctrl.robot.params, record.flight
        tau = obs.time - ctrl._phase_start - ctrl.settings.sensor_delay  # when sampled
        state = measure_flight(params, obs.q, obs.v, tau)
        g = params.gravity
        for i, value in enumerate((1.0, state.cog_velocity[0], state.cog_velocity[1] + g * tau,
                                   state.mu_G)):
            self._takeoff[i] += value
        if tau < s.takeoff_check:
            return False
        n, vx, vy_to, mu = self._takeoff
        vx, vy_to, mu = vx / n, vy_to / n, mu / n
        self._takeoff = None  # once per flight
        if (abs(vy_to - plan.Ydot_G_to) <= s.takeoff_tolerance
                or abs(vx - plan.objective.velocity) > s.velocity_tolerance
                or plan.T_fl - tau <= s.min_remaining):
            return False
        averaged = dataclasses.replace(state, cog_velocity=(vx, vy_to - g * tau), mu_G=mu)
        self._replan_flight(ctrl, record, averaged, takeoff=True)
        self._window = []
        return True

    def _request(self, ctrl: HoppingController, record: HopRecord,
                 offset: float, planned: bool = False) -> LandingRequest:
        """The landing on the hop's foothold moved by ``offset`` [m].

        The objective's foothold, or with ``planned`` the flight plan's (the objective's step
        plus the foothold loop's correction, which a take-off error's replan keeps).
        """
        plan = record.flight
        shape, motion, start = plan.touchdown_shape, plan.foot_motion, plan.takeoff_foot
        step = plan.objective.step_length if planned else record.objective.step_length
        return LandingRequest(
            foothold_x=start[0] + step + offset,
            height=start[1] + record.objective.step_height,
            clearance=ctrl.settings.touchdown_clearance,
            knee=shape.theta12, hip=shape.theta23, max_swing=self.settings.max_swing,
            foot_velocity=(motion.xdot, motion.ydot),
            foot_acceleration=(motion.xddot, float(motion.yddot)),  # type: ignore[arg-type]
        )

    def _replan_flight(self, ctrl: HoppingController, record: HopRecord,
                       state: FlightState, takeoff: bool = False) -> None:
        """Replan the rest of the flight to the foothold whose stance keeps its margins.

        Footholds from the hop's own one outwards in the direction the COG velocity left the
        plan (a robot pushed forward steps further, as a Raibert hopper places its foot ahead
        of a COG that is too fast, and the stance after it brakes); for each, the remainder
        to it and the stance that eq. (28) gives from its predicted touch-down to the next
        hop's take-off are planned, and the first whose stance keeps ``stance_margin``
        (:func:`stance_margin`) is flown, else the one with the best margin. A ``takeoff``
        error (``RecoverySettings.takeoff_errors``) lands on the flight plan's own foothold.
        Early in a flight (``FOLLOW_UP_TIME``), when footholds could not be planned to and
        none kept its margin, nothing is flown yet: the watch tries again at its next check.
        """
        assert ctrl._refs is not None
        params = ctrl.robot.params
        start_acc = _table_acceleration(ctrl._refs, state.time)
        guess = None if self._remainder is None else self._remainder.touchdown_angles[1]
        off = state.cog_velocity[0] - record.flight.objective.velocity
        step = math.copysign(self.settings.foothold_step, off)
        best: tuple[float, FlightRemainder, LandingRequest] | None = None
        unreachable = False  # a foothold the remainder could not be planned to
        for i in range(1 if takeoff else self.settings.foothold_candidates + 1):
            request = self._request(ctrl, record, i * step, takeoff)
            try:
                remainder = plan_remainder(params, state, start_acc, request, guess)
            except (InfeasibleHopError, np.linalg.LinAlgError):
                unreachable = True
                continue
            score = self._landing_margin(ctrl, record, remainder, request)
            if best is None or score > best[0]:
                best = (score, remainder, request)
            if score >= self.settings.stance_margin:
                break
        if best is None or (unreachable and best[0] < self.settings.stance_margin
                            and state.time < FOLLOW_UP_TIME):
            # keep flying the plan: the touch-down will do what it can. In the first
            # FOLLOW_UP_TIME of a flight the foot is still near the ground and the further
            # footholds' remainders dip below it: a stance short of its margins is not taken
            # while one of them may clear it at a later check (+3 N s at 92.5 % of the
            # stance: up to 6 ms only the own foothold, margin -2.3; at 12 ms one 100 mm on,
            # 0.37; flying the own one cost 4 hops to recover)
            return
        remainder, request = best[1], best[2]
        times, step_t = _grid(remainder.touchdown_time, ctrl.settings.reference_step)
        table = remainder.table(params, times, step_t, ctrl.settings.gains.feedforward)
        if ctrl.settings.late_references:  # a late contact finds the leg moving, as planned
            scale = rate_scale(remainder.state.cog_velocity[0], request.foot_velocity[0])
            table = continue_table(table, table.q_ref[-1], scale * table.v_ref[-1],
                                   ctrl.settings.late_window)
        ctrl._refs = table
        if ctrl._landing_filter is not None:  # the flight flown is no longer its plan
            ctrl._landing_filter.stop()
        ctrl._phase_key += 1  # the references changed: no cached schedule applies
        ctrl._schedule = None
        self._remainder = remainder
        self.replans[record.index] = self.replans.get(record.index, 0) + 1

    def _landing_margin(self, ctrl: HoppingController, record: HopRecord,
                        remainder: FlightRemainder, request: LandingRequest) -> float:
        """The stance margin after the predicted touch-down of ``remainder`` (-inf: none)."""
        spec = ctrl._hop_source(record.index + 1)
        if spec is None:
            return 0.0
        q, v, held = remainder.touchdown_state(ctrl.robot.params, request.foot_velocity)
        try:
            nxt = ctrl._plan_flight(spec, remainder.foothold)
            touchdown = plan_touchdown(
                ctrl.robot, q, v, record.flight, nxt, impact_method=ctrl.settings.impact_method,
                require_compression=False, held_torques=held,
                cog_speed=measured_speed(remainder.state.cog_velocity[0]))
        except PinhopError:
            return -math.inf
        assert touchdown.stance is not None
        return stance_margin(ctrl._nominal_robot, touchdown.stance)

    # -- the touch-down --------------------------------------------------------------------

    def pushed(self, ctrl: HoppingController, record: HopRecord, q: np.ndarray,
               v: np.ndarray) -> bool:
        """Whether ``record``'s flight was disturbed (seen by the watch, else at landing)."""
        if self.flight:  # the watch saw the flight (averaged): it decided already
            return record.index in self.disturbed
        plan = record.flight
        tau = (record.touchdown_time or record.takeoff_time) - record.takeoff_time
        measured = measure_flight(ctrl.robot.params, q, v, tau)
        expected = (plan.objective.velocity, plan.Ydot_G_to - ctrl.robot.params.gravity * tau,
                    plan.mu_G)
        if self._off((*measured.cog_velocity, measured.mu_G), expected) > 1.0:
            self.disturbed.add(record.index)  # the flight left its plan (unwatched or late)
        return record.index in self.disturbed

    def touchdown(self, ctrl: HoppingController, record: HopRecord, q: np.ndarray,
                  v: np.ndarray, spec: HopSpec, nxt: FlightPlan,
                  held: np.ndarray | None) -> tuple[Touchdown, FlightPlan]:
        """Plan the stance after ``record``'s flight; after a push, from what was measured."""
        measured = measure_flight(ctrl.robot.params, q, v, 0.0)
        pushed = self.pushed(ctrl, record, q, v)
        # eq. (28) with the COG speed the robot has after a push, not the one planned
        speed = measured_speed(measured.cog_velocity[0]) if pushed else None
        if speed is None and ctrl.settings.measured_stance_time:  # as measured_touchdown does
            speed = landing_speed(measured.cog_velocity[0], record.flight.objective.velocity)

        def stance(next_flight: FlightPlan) -> Touchdown:
            return plan_touchdown(
                ctrl.robot, q, v, record.flight, next_flight,
                impact_method=ctrl.settings.impact_method, require_compression=False,
                held_torques=held, cog_speed=speed,
            )

        if not (pushed and self.objectives):
            return stance(nxt), nxt
        return self._choose_next(ctrl, spec, nxt, measured.cog_velocity[0], stance)

    def _choose_next(self, ctrl: HoppingController, spec: HopSpec, nxt: FlightPlan,
                     measured: float, stance: Callable[[FlightPlan], Touchdown]
                     ) -> tuple[Touchdown, FlightPlan]:
        """The next flight closest to the objective whose stance keeps its margins.

        Velocities from the objective's toward ``measured``; for each, the stance that
        eq. (28) gives from the measured touch-down is checked by inverse dynamics
        (:func:`pinhop.planning.limits.check_stance_limits`: ZMP in the foot, friction,
        a pushing ground), and the hop after it must be able to return to the objective
        (:func:`pinhop.feasibility.guard.check_hop`). The first with a relative margin of
        at least ``stance_margin`` is taken, else the one with the best margin.
        """
        nominal = spec.objective.velocity
        n = self.settings.velocity_candidates
        best: tuple[float, Touchdown, FlightPlan] | None = None
        errors: list[str] = []
        for i in range(n + 1):
            velocity = nominal + (measured - nominal) * i / (n + 1)
            if velocity <= 0.05:
                continue
            candidate = dataclasses.replace(
                spec, objective=dataclasses.replace(spec.objective, velocity=velocity))
            try:
                plan = nxt if i == 0 else ctrl._plan_flight(candidate, nxt.takeoff_foot)
                touchdown = stance(plan)
            except PinhopError as exc:
                errors.append(str(exc))
                continue
            assert touchdown.stance is not None
            score = stance_margin(ctrl._nominal_robot, touchdown.stance)
            if i > 0 and not check_hop(ctrl._nominal_robot, spec, candidate).feasible:
                score = min(score, -1.0)  # no way back to the objective from there
            if score >= self.settings.stance_margin:
                return touchdown, plan
            if best is None or score > best[0]:
                best = (score, touchdown, plan)
        if best is None:
            raise InfeasibleHopError(f"no recovery hop: {errors[-1] if errors else ''}")
        return best[1], best[2]


def stance_margin(robot: Robot, plan: StancePlan) -> float:
    """The smallest relative margin of a stance's ZMP, friction and normal force [-]."""
    report = check_stance_limits(robot, plan, samples=STANCE_SAMPLES)
    p = robot.params
    margins = [report.check("zmp_toe").margin / p.toe_length,
               report.check("zmp_heel").margin / p.heel_length,
               report.check("friction").margin / DEFAULT_FRICTION]
    if report.check("normal_force").margin < 0.0:
        margins.append(-1.0)
    margins = [m if math.isfinite(m) else -1.0 for m in margins]
    return min(margins)
