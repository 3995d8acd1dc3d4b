"""Stance-push recovery (issue 13): a force balance watches the stance, its rest is replanned.

The flight watch of :mod:`pinhop.control.recovery` compares the measured COG momentum with
the plan, which works in a free flight only: in stance the measured COG velocity leaves the
stance plan by up to 1 m/s in every stance, pushed or not (the compliant ground, the
impact). What does hold in stance is the balance of the robot's linear momentum with the
forces on it: ``d/dt (M Xdot_G) = R_x`` (horizontally, the ground force R is in the
observation's contact information), so

    r(t) = M Xdot_G(t) - integral of R_x from the first sample to t

stays constant unless an outside force acts; a horizontal push of J N s moves it by J.
:class:`ForceBalance` keeps r sample by sample (trapezoids of the measured force) and
reports its change over a window a little longer than a push. Neither the ground's
compliance (it moves the foot, not the balance) nor the impact (the settling time after the
touch-down is left out) changes r; sensor noise is averaged over a few samples.

When the change exceeds ``StanceWatchSettings.impulse_tolerance`` (switch
``ControllerSettings.stance_watch``), the rest of the stance is replanned from the measured
state with the stance planner (:func:`pinhop.planning.stance.planned_stance`: quintics from
the measured joints, at the foothold, to the next take-off), its duration from eq. (28)
applied from the measured COG (position and forward speed) to the take-off. If that stance
does not keep its ZMP, friction and normal-force margins
(:func:`pinhop.control.recovery.stance_margin`), the next flight's velocity is moved from
the objective toward the measured speed, as ``recovery_objectives`` does after a pushed
flight, and the first velocity whose stance keeps its margins (and after which the
objective's hop is feasible again) is taken. The push goes on for ~10 ms after it is first
seen: the stance is replanned again while the balance keeps moving. With too little stance
left the watch leaves the take-off to the flight watch.

With the flight-push recovery on (``replan_flight``), a detected stance push also marks the
next flight disturbed (its step is the push's: the foothold loop does not learn it, its
touch-down chooses the recovery hop) and has its take-off watched at the flight watch's
follow-up tolerance (:attr:`pinhop.control.recovery.PushRecovery.watched_takeoffs`), and
the one after it too (a recovery stance works at its limits and takes off a little off):
the flight after a pushed stance typically leaves its plan by less than the flight
watch's tolerance, enough to land 15-20 mm off.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from pinhop.control.recovery import stance_margin
from pinhop.control.replan import measure_flight
from pinhop.control.schedule import CommandSchedule
from pinhop.errors import ConfigurationError, PinhopError
from pinhop.feasibility.guard import check_hop
from pinhop.planning.stance import StancePlan, planned_stance
from pinhop.planning.touchdown import cog_x
from pinhop.validation import check_fields

if TYPE_CHECKING:
    from pinhop.control.observation import Observation
    from pinhop.planning.flight import FlightPlan

#: The controller as this module sees it (it cannot import pinhop.control.hopping: cycle).
HoppingController = Any
#: Recovery stances in a row after a stance push whose take-off is watched closely too
#: (the pushed hop's next two take-offs; a longer chain would let sensor noise, which the
#: close watch sees as a push, keep itself going: 200 noisy hops failed that way).
WATCHED_CHAIN = 1


@dataclass(frozen=True)
class StanceWatchSettings:
    """Tuning of the stance watch (``ControllerSettings.stance_watch``).

    Attributes:
        check_period: Time between two checks in stance [s] (the stance's schedule expires
            this often; with sampled sensors the controller sees every sample anyway).
        settle: Time after the touch-down (or a contact regained after a bounce) before
            the balance starts [s]: the impact's force peak lasts a few ms, too short for
            samples every few ms to integrate.
        window: The balance's change is taken over this long [s]: a push (~10 ms) and
            ``average``.
        average: The balance is averaged over this long at each end of the window [s]
            (sensor noise: 4 samples of issue 13's 1 ms sensors, 2 checks without them).
        impulse_tolerance: Change of the balance that counts as a push [N s]. Unpushed,
            the balance moves by less than 0.35 N s (nominal, ground k = 3e4 N/m, body mass
            +-20 %) and 0.6 N s with issue 13's sensor noise and 2 ms delay; a 3 N s push
            moves it by 3 N s.
        follow_up: For this long after a push is first seen the stance is replanned again
            when the balance moved by ``follow_up_fraction`` of the tolerance since [s].
        follow_up_fraction: See ``follow_up``.
        min_remaining: No replan with less than this left to the take-off [s].
        velocity_candidates: Next-flight velocities tried between the objective and the
            measured speed when the replanned stance misses its margins.
        stance_margin: Relative margin (ZMP, friction) a replanned stance must keep [-].
        replan_floor: In the first ``early`` seconds of a stance, with no candidate stance
            above this margin [-], the stance is not replanned (the push is still marked for
            the flight watch): the state measured there is still off the plan by the
            impact on the compliant ground, and a replan from it (-3 N s at 2.5 % of the
            stance) failed where the references' servos recover in 2 hops. Later a
            replanned stance does better than the old references even past its limits.
        early: See ``replan_floor`` [s].
    """

    check_period: float = 2e-3
    settle: float = 4e-3
    window: float = 0.016
    average: float = 4e-3
    impulse_tolerance: float = 1.5
    follow_up: float = 0.015
    follow_up_fraction: float = 0.3
    min_remaining: float = 0.02
    velocity_candidates: int = 5
    stance_margin: float = 0.3
    replan_floor: float = -1.0
    early: float = 0.03

    def __post_init__(self) -> None:
        """Validate the numbers."""
        check_fields(self)
        for name, low, high in (("check_period", 1e-4, 0.02), ("settle", 0.0, 0.05),
                                ("window", 1e-3, 0.1), ("average", 0.0, 0.05),
                                ("impulse_tolerance", 1e-3, 100.0),
                                ("follow_up", 0.0, 0.1), ("follow_up_fraction", 0.01, 1.0),
                                ("min_remaining", 0.0, 0.2), ("stance_margin", -1.0, 1.0),
                                ("replan_floor", -math.inf, 1.0), ("early", 0.0, 0.2)):
            value = getattr(self, name)
            if not low <= value <= high:
                raise ConfigurationError(
                    f"StanceWatchSettings.{name} must be in [{low:g}, {high:g}], got {value}")
        if not 1 <= self.velocity_candidates <= 50:
            raise ConfigurationError("StanceWatchSettings.velocity_candidates must be in "
                                     f"[1, 50], got {self.velocity_candidates}")


class ForceBalance:
    """The horizontal momentum balance of one stance, ``M Xdot_G - integral of R_x`` [N s]."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.residuals: list[float] = []
        self._impulse = 0.0
        self._force = 0.0

    def add(self, time: float, momentum: float, force: float) -> None:
        """One sample: the measured momentum M Xdot_G [N s] and ground force R_x [N]."""
        if self.times:
            dt = time - self.times[-1]
            if dt <= 0.0:
                return  # the same sample again (a call without a new observation)
            self._impulse += 0.5 * (force + self._force) * dt
        self._force = force
        self.times.append(time)
        self.residuals.append(momentum - self._impulse)

    def change(self, window: float, average: float) -> float:
        """How much the balance moved over the last ``window`` [N s] (0 with < 2 samples).

        The mean of the residuals of the last ``average`` seconds minus the mean of those of
        the ``average`` seconds that end ``window`` before the last sample (the first
        ``average`` seconds of a balance younger than that).
        """
        if len(self.times) < 2:
            return 0.0
        times, values = np.asarray(self.times), np.asarray(self.residuals)
        eps = 1e-9
        now = values[times > times[-1] - average - eps]
        end = max(times[-1] - window, times[0] + average)
        before = values[(times <= end + eps) & (times > end - average - eps)]
        return float(np.mean(now) - np.mean(before if before.size else values[:1]))

    def since(self, index: int, average: float) -> float:
        """How much the balance moved since sample ``index`` [N s] (last ``average`` s)."""
        times, values = np.asarray(self.times), np.asarray(self.residuals)
        index = min(index, len(times) - 1)
        return float(np.mean(values[times > times[-1] - average - 1e-9]) - values[index])


class StanceWatch:
    """The stance watch and replanning of :class:`~pinhop.control.hopping.HoppingController`.

    The controller owns one when ``ControllerSettings.stance_watch`` is on and calls
    :meth:`schedule` on every observation in stance (after its own phase switches).
    """

    def __init__(self, controller: HoppingController) -> None:
        self.settings: StanceWatchSettings = controller.settings.stance_recovery
        self.reset()

    def reset(self) -> None:
        """Forget the run (a controller reset)."""
        self._record: Any = None
        self._balance = ForceBalance()
        self._pushed_at = -math.inf
        self._replanned_at = 0  # the balance's sample index at the last replan
        self._current: StancePlan | None = None  # the stance replanned last, if any
        self._speeds: list[tuple[float, float]] = []  # (time, forward COG speed) [s, m/s]
        self._contact_at: float | None = None  # when the foot last came down [s]
        self._planned_next: FlightPlan | None = None  # the next flight planned at touch-down
        #: Per hop: the time into its stance a push was first seen [s].
        self.detections: dict[int, float] = {}
        #: Per hop: the number of stance replans.
        self.replans: dict[int, int] = {}
        #: Per hop: the next flight's velocity chosen when it is not the objective's [m/s].
        self.velocities: dict[int, float] = {}
        #: Largest |change| of the balance per hop's stance [N s] (for reports and tests).
        self.largest: dict[int, float] = {}
        # hops whose take-off the flight watch watches closely: 0 right after a pushed
        # stance, n after n recovery stances since
        self._watched: dict[int, int] = {}

    def schedule(self, ctrl: HoppingController, obs: Observation) -> CommandSchedule | None:
        """The stance's schedule, replanned if needed, expiring at the next check."""
        if ctrl.done or ctrl._refs is None or ctrl._next_flight is None:
            return None
        record = ctrl.records[-1]
        if record is not self._record:
            self._record, self._balance, self._current = record, ForceBalance(), None
            self._pushed_at, self._replanned_at, self._speeds = -math.inf, 0, []
            self._contact_at, self._planned_next = record.touchdown_time, ctrl._next_flight
            recovery = getattr(ctrl, "_recovery", None)
            # the recovery stance after a pushed stance's flight: its take-off, at the limits
            # of ZMP and friction, may be off too (only in the chain a stance push starts:
            # the flight watch's own noise-triggered replans must not start one)
            generation = self._watched.get(record.index, WATCHED_CHAIN) + 1
            if recovery is not None and record.index in recovery.disturbed and (
                    generation <= WATCHED_CHAIN):
                recovery.watched_takeoffs.add(record.index + 1)
                self._watched[record.index + 1] = generation
        if obs.contact.in_contact:
            if self._contact_at is None:  # back on the ground after a bounce: a new impact
                self._contact_at = obs.time - ctrl.settings.sensor_delay
                self._balance, self._replanned_at, self._speeds = ForceBalance(), 0, []
            self._watch(ctrl, record, obs)
        else:
            self._contact_at = None
        base = ctrl._schedule_for(False, math.inf)
        return CommandSchedule(base.start, base.table, base.kp, base.kd, base.zmp_window,
                               base.sinkage,
                               min(base.expires_at, obs.time + self.settings.check_period))

    def _watch(self, ctrl: HoppingController, record: Any, obs: Observation) -> None:
        s = self.settings
        sample_time = obs.time - ctrl.settings.sensor_delay
        since_touchdown = sample_time - record.touchdown_time
        assert self._contact_at is not None
        if sample_time - self._contact_at < s.settle:
            return
        params = ctrl.robot.params
        state = measure_flight(params, obs.q, obs.v, 0.0)
        mass = params.total_mass
        self._speeds = [*(x for x in self._speeds if x[0] > sample_time - s.average - 1e-9),
                        (sample_time, state.cog_velocity[0])]
        self._balance.add(sample_time, mass * state.cog_velocity[0], float(obs.contact.force[0]))
        change = self._balance.change(s.window, s.average)
        largest = self.largest.get(record.index, 0.0)
        self.largest[record.index] = max(largest, abs(change))
        hop = record.index
        if hop not in self.detections:
            if abs(change) <= s.impulse_tolerance:
                return
            self.detections[hop] = since_touchdown
            self._pushed_at = sample_time
            recovery = getattr(ctrl, "_recovery", None)
            if recovery is not None:  # the next flight's step is the push's, not a bias,
                recovery.disturbed.add(hop + 1)  # and its take-off is watched closely
                recovery.watched_takeoffs.add(hop + 1)
                self._watched[hop + 1] = 0
        elif sample_time - self._pushed_at > s.follow_up or abs(
                self._balance.since(self._replanned_at, s.average)) <= (
                    s.follow_up_fraction * s.impulse_tolerance):
            return
        self._replanned_at = len(self._balance.residuals) - 1
        self._replan(ctrl, record, obs, sample_time)

    def _replan(self, ctrl: HoppingController, record: Any, obs: Observation,
                sample_time: float) -> None:
        """Replan the rest of the stance from the measured state (see the module)."""
        s = self.settings
        plan: StancePlan = record.stance if self._current is None else self._current
        elapsed = sample_time - ctrl._phase_start
        if ctrl._refs.duration - elapsed < s.min_remaining:
            return  # the take-off is too close: the flight watch takes it from there
        start = self._start_state(ctrl, plan, obs, elapsed)
        speed = float(np.mean([x[1] for x in self._speeds]))
        spec, nominal = ctrl._next_spec, self._planned_next
        assert nominal is not None
        best: tuple[float, StancePlan, FlightPlan] | None = None
        n = s.velocity_candidates
        for i in range(n + 1):
            objective = spec.objective.velocity
            velocity = objective + (speed - objective) * i / (n + 1)
            if velocity <= 0.05:
                continue
            try:
                nxt = nominal if i == 0 else ctrl._plan_flight(dataclasses.replace(
                    spec, objective=dataclasses.replace(spec.objective, velocity=velocity)),
                    nominal.takeoff_foot)
                stance = self._stance(ctrl, start, speed, nxt)
            except (PinhopError, np.linalg.LinAlgError):
                continue
            if stance.duration < s.min_remaining:
                continue
            score = stance_margin(ctrl._nominal_robot, stance)
            if i > 0:
                candidate = dataclasses.replace(spec, objective=dataclasses.replace(
                    spec.objective, velocity=velocity))
                if not check_hop(ctrl._nominal_robot, spec, candidate).feasible:
                    score = min(score, -1.0)
            if best is None or score > best[0]:
                best = (score, stance, nxt)
            if score >= s.stance_margin:
                break
        early = sample_time - record.touchdown_time < s.early
        if best is None or (early and best[0] < s.replan_floor):
            return  # early, a stance that far off its limits does worse than the references
        _, stance, nxt = best
        self._install(ctrl, record, stance, nxt, sample_time)

    def _start_state(self, ctrl: HoppingController, plan: StancePlan, obs: Observation,
                     elapsed: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The measured joints at the foothold, at rest; the references' accelerations."""
        q = np.array(obs.q, dtype=float)
        v = np.array(obs.v, dtype=float)
        q[0], q[1] = plan.foothold
        v[0] = v[1] = 0.0
        _, _, a = plan.state(min(max(elapsed, 0.0), plan.duration))
        a = np.array(a, dtype=float)
        a[0] = a[1] = 0.0
        return q, v, a

    def _stance(self, ctrl: HoppingController, start: tuple[np.ndarray, np.ndarray, np.ndarray],
                speed: float, nxt: FlightPlan) -> StancePlan:
        """The stance from ``start`` to ``nxt``'s take-off, its duration from eq. (28)."""
        takeoff = nxt.takeoff_state_q_v_a()
        params = ctrl.robot.params
        mean = 0.5 * (max(speed, 1e-3) + nxt.objective.velocity)
        duration = (cog_x(params, takeoff[0]) - cog_x(params, start[0])) / mean
        return planned_stance(ctrl.robot, start, takeoff, duration)

    def _install(self, ctrl: HoppingController, record: Any, stance: StancePlan,
                 nxt: FlightPlan, sample_time: float) -> None:
        """Track ``stance`` from ``sample_time`` on and take off into ``nxt``."""
        ctrl._refs = ctrl._stance_references(stance)
        ctrl._phase_start = sample_time
        ctrl._phase_key += 1  # the references changed: no cached schedule applies
        ctrl._schedule = None
        if nxt.objective.velocity != ctrl._next_spec.objective.velocity:
            self.velocities[record.index] = nxt.objective.velocity
        else:
            self.velocities.pop(record.index, None)
        ctrl._next_flight = nxt
        self._current = stance
        self.replans[record.index] = self.replans.get(record.index, 0) + 1
