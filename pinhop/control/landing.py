"""A touch-down that tolerates early and late contact, and a filtered touch-down state.

Issue 13. The paper's touch-down (section 4.1's foot motion: Xdot_F = -1 m/s, Ydot_F = 0,
Yddot_F = -2 g) is tangential: the planned foot height has a local maximum at T_fl, so the
foot skims the ground and a foot that flies 0.5 mm low lands ~10 ms early, 9 mm off in x.
Switchable remedies (``ControllerSettings.landing_descent``, ``late_references``,
``touchdown_filter`` with ``sensor_delay``, ``measured_stance_time``):

* :func:`descending_motion`: plan each flight to end with the foot *descending* at a
  given speed (Ydot_F^td < 0). The foot then meets the ground at a steep angle, and a height
  error ``dh`` of the foot or of the ground costs ``dh / descent`` of timing and
  ``|Xdot_F| dh / descent`` of foothold instead of ``sqrt(dh / g)``-like skims (a 2 cm
  surprise of the ground: ~40 ms and 40 mm tangentially). The stance is planned at the real
  touch-down from the measured state (:meth:`HoppingController._touchdown`), so the impact of
  the descending foot is what the planner predicts.
* :func:`extend_late`: the flight's references go on past T_fl (instead of stopping dead)
  at the touch-down rates scaled so that the foot holds its x (:func:`late_rate_scale`).
* :class:`TouchdownFilter`: the touch-down state from all the flight's samples instead of
  the last (noisy, possibly delayed) one. The flight plan is known and the robot follows it
  closely, so each sample's deviation from the plan (measured minus planned, in the paper's
  coordinates) is a slowly varying signal plus the sensor noise; a least-squares line
  through the deviations of the flight's last ``window`` seconds, evaluated at the
  touch-down instant, removes most of the noise (the end point of a line fitted to N
  samples has ``2 / sqrt(N)`` of one sample's deviation: 0.18 with the 120 samples of
  120 ms at 1 kHz) and extrapolates over the sample period and the known delay
  (``ControllerSettings.sensor_delay``).
* :func:`measured_touchdown`: eq. (28) on the measured COG speed of a flight gone wrong.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from pinhop.control.observation import Observation
from pinhop.control.schedule import ReferenceTable
from pinhop.model.coordinates import paper_to_q, paper_to_v, q_to_paper, v_to_paper
from pinhop.model.robot import Robot
from pinhop.planning.flight import FlightPlan, FootMotion, KickFactors
from pinhop.planning.impact import ImpactMethod
from pinhop.planning.touchdown import Touchdown, plan_touchdown

#: Flight samples the filter fits by default: the last 120 ms of the flight [s].
FILTER_WINDOW = 0.12
#: A measured forward COG speed within this of the planned one is taken as the planned one
#: by :func:`measured_touchdown` [m/s]: with the sensors of issue 13 (5e-2 rad/s, 1 kHz) the
#: filtered speed scatters by ~1 cm/s, which eq. (28) would turn into stance-time noise; a
#: flight that went wrong is off by 0.1 m/s (body mass -20 %).
SPEED_TOLERANCE = 0.03
#: How late past the end of the flight's references (T_fl, or T_fl + the late window) a
#: contact the filter still extrapolates to [s].
HELD_LATENESS = 0.005
#: Degree of the polynomial fitted to the deviations from the plan.
FIT_DEGREE = 1
#: Fewest samples for a fit; with fewer the measured state is used as it is.
MIN_FIT_SAMPLES = 4
#: The samples count as noisy, and the fit replaces the sample, only when the residual
#: scatter about the fit exceeds these in the foot height Y_F [m] and in theta3 [rad] (the
#: two coordinates the tracking error barely moves). Issue 13's sensors (2 mm on the foot,
#: 5e-3 rad) scatter by 1.8 - 2.2 mm and 7 - 10 mrad; noiseless samples taken every 2 ms by
#: the flight watch by at most 0.3 mm and 1.4 mrad (robot model 10 % off in the link
#: masses), and there the fit's misfit (not noise) moved the steps by 3 mm. Noise below
#: these floors is left in the sample (it costs less than the fit's misfit).
NOISE_FLOOR = (1e-3, 3e-3)
#: How long after T_fl :func:`extend_late` continues the references by default [s] (a late
#: contact; ``ControllerSettings.late_window``).
LATE_WINDOW = 0.04


def descending_motion(
    motion: FootMotion | KickFactors | None, descent: float
) -> FootMotion | KickFactors | None:
    """The touch-down foot motion ``motion`` with the foot descending at ``descent`` [m/s].

    ``None`` (section 4.1's motion) and a :class:`FootMotion` keep their horizontal velocity
    and accelerations and get ``Ydot_F^td = -descent``; :class:`KickFactors` (relative to
    the COG's motion, which only the planner knows) are returned unchanged, as is any motion
    when ``descent`` is 0.
    """
    if descent == 0.0 or isinstance(motion, KickFactors):
        return motion
    base = motion if motion is not None else FootMotion()
    return FootMotion(base.xdot, -descent, base.xddot, base.yddot)


def measured_touchdown(
    robot: Robot,
    q: np.ndarray,
    v: np.ndarray,
    flight: FlightPlan,
    next_flight: FlightPlan,
    *,
    impact_method: ImpactMethod | str = ImpactMethod.NEWTON_EULER,
    require_compression: bool = True,
    held_torques: np.ndarray | None = None,
) -> Touchdown:
    """:func:`~pinhop.planning.touchdown.plan_touchdown` with eq. (28) on the measured state.

    Eq. (28) takes the stance time from the COG's way to the next take-off at the mean of
    the two flights' forward speeds; the paper uses the planned speed of the flight that
    ended (its objective). A flight that went wrong (a robot lighter than the model: the
    first flight lands 36 ms early at 0.90 m/s instead of 1) then gets a stance too short
    for the way it has to go (T_st < 0 two hops later). Here Xdot_G^old is the COG's
    measured forward speed at touch-down (``q, v`` before the impact, the model's COG).
    """
    data = robot.model.createData()
    pin.centerOfMass(robot.model, data, q, v)
    speed = landing_speed(float(data.vcom[0][0]), flight.objective.velocity)
    return plan_touchdown(
        robot, q, v, flight, next_flight, impact_method=impact_method,
        require_compression=require_compression, held_torques=held_torques, cog_speed=speed,
    )


def landing_speed(measured: float, planned: float) -> float:
    """The forward COG speed eq. (28) takes at a touch-down [m/s] (:func:`measured_touchdown`).

    The measured one, unless it is within ``SPEED_TOLERANCE`` of the planned one (noise of
    the measurement, not a flight gone wrong).
    """
    return planned if abs(measured - planned) <= SPEED_TOLERANCE else measured


def _paper_state(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(X_F, Y_F, theta12, theta23, theta3) and their rates as one row of 10."""
    return np.array((*q_to_paper(q), *v_to_paper(q, v)))


def _from_paper(row: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio ``(q, v)`` from a row of :func:`_paper_state`."""
    x, y, t12, t23, t3 = (float(c) for c in row[:5])
    q = paper_to_q(t12, t23, t3, x, y)
    v = paper_to_v(q, *(float(c) for c in row[5:]))
    return q, v


def planned_states(plan: FlightPlan, times: np.ndarray, late_window: float = math.inf
                   ) -> np.ndarray:
    """The plan's rows of :func:`_paper_state` at flight times ``times`` [s], shape (n, 10).

    Beyond T_fl (a late contact) the plan goes on as :func:`extend_late` continues the
    references: the shape at the scaled touch-down rates, the foot at the COG's velocity
    plus the scaled share of the leg (the body's own rotation read the same way). Beyond
    ``T_fl + late_window`` (where the extended references end) the shape is held and the
    foot goes on at the COG's velocity.
    """
    times = np.asarray(times, dtype=float)
    t = np.clip(times, 0.0, plan.T_fl)
    order = np.argsort(t, kind="stable")
    grid = t[order] if t.size > 1 else np.repeat(t, 2)  # the sampler integrates over pieces
    sampled = plan.sample(grid, orders=(0, 1, 2), foot=(0, 1, 2))
    (z12, z23, th3), (d12, d23, d3), (a12, a23, a3) = sampled.angles
    (x, y), (xd, yd), (xa, ya) = sampled.foot
    rows = np.empty((t.size, 15))
    rows[order] = np.stack(
        (x, y, z12, z23, th3, xd, yd, d12, d23, d3, xa, ya, a12, a23, a3), axis=1
    )[: t.size]
    late = np.maximum(times - plan.T_fl, 0.0)[:, None]
    moving = np.minimum(late, late_window)  # the extended references' share
    alpha = late_rate_scale(plan)
    rates = rows[:, 5:10].copy()
    rates[:, 2:] *= alpha  # the shape's rates scaled as extend_late scales them
    cog = np.asarray(plan.touchdown.cog_velocity)
    rates[:, :2] = cog + alpha * (rows[:, 5:7] - cog)  # the foot: the COG's plus the leg's
    held = np.zeros_like(rates)
    held[:, :2] = cog  # the references ended: the shape held, the foot with the COG
    rows[:, :5] += np.where(late > 0.0, moving * rates + (late - moving) * held, 0.0)
    rows[:, 5:10] = np.where(late > late_window, held,
                             np.where(late > 0.0, rates, rows[:, 5:10]))
    return rows[:, :10]


def late_rate_scale(plan: FlightPlan) -> float:
    """The factor on the touch-down rates that holds the foot's x after T_fl [-].

    The foot's world velocity is the COG's plus what the leg's rates add; scaling the
    rates by ``a`` gives ``Xdot_G + a (Xdot_F - Xdot_G)``, zero for
    ``a = Xdot_G / (Xdot_G - Xdot_F)`` (0.5 for section 4.1's Xdot_F = -nu), which also
    leaves the foot descending (faster than the COG's share alone).
    """
    return rate_scale(float(plan.touchdown.cog_velocity[0]),
                      float(plan.touchdown.foot_velocity[0]))


def rate_scale(xdot_g: float, xdot_f: float) -> float:
    """:func:`late_rate_scale` from the touch-down's forward COG and foot velocities [-]."""
    if not xdot_g - xdot_f > 0.0:
        return 1.0
    return min(max(xdot_g / (xdot_g - xdot_f), 0.0), 1.0)


def extend_late(table: ReferenceTable, plan: FlightPlan, duration: float = LATE_WINDOW
                ) -> ReferenceTable:
    """``table`` (the flight's references up to T_fl) continued ``duration`` beyond T_fl.

    A contact after T_fl then finds the leg still moving (with the paper's table the
    angles stop dead at T_fl and the foot falls with the body, forward at the COG's
    speed): the angles continue at the touch-down rates times :func:`late_rate_scale`,
    so that the foot holds its x and descends, the feed-forward torques are held.
    """
    end = plan.sample(np.array([plan.T_fl, plan.T_fl]), orders=(0, 1), foot=())
    (z12, z23, th3), (d12, d23, d3) = (a[:, -1] for a in end.angles)
    q = np.array([th3 - z23 - z12, z12, z23])
    v = late_rate_scale(plan) * np.array([d3 - d23 - d12, d12, d23])
    return continue_table(table, q, v, duration)


def continue_table(table: ReferenceTable, q: np.ndarray, v: np.ndarray, duration: float
                   ) -> ReferenceTable:
    """``table`` continued ``duration`` [s] from the joint angles ``q`` at rates ``v``.

    The feed-forward torques are held (:func:`extend_late`; a replanned flight's remainder,
    :mod:`pinhop.control.recovery`, is continued the same way from its own end).
    """
    n = max(int(math.ceil(duration / table.step)), 1)
    s = table.step * np.arange(1, n + 1)[:, None]
    q_late = q + s * v
    v_late = np.repeat(v[None, :], n, axis=0)
    tau_late = np.repeat(table.tau_ff[-1:], n, axis=0)
    return ReferenceTable(
        table.duration + n * table.step, table.step,
        np.concatenate((table.q_ref, q_late)), np.concatenate((table.v_ref, v_late)),
        np.concatenate((table.tau_ff, tau_late)),
    )


def _noisy(basis: np.ndarray, deviation: np.ndarray, coefficients: np.ndarray) -> bool:
    """Whether the fitted samples are noisy (their scatter about the fit over NOISE_FLOOR).

    The scatter of a coordinate is the RMS of its residuals, the fit's degrees of freedom
    removed.
    """
    residuals = deviation - basis @ coefficients
    dof = max(basis.shape[0] - basis.shape[1], 1)
    scatter = np.sqrt(np.sum(residuals**2, axis=0) / dof)
    return bool(scatter[1] > NOISE_FLOOR[0] and scatter[4] > NOISE_FLOOR[1])


class TouchdownFilter:
    """The flight's samples, and the touch-down state fitted to them (see the module doc).

    Args:
        window: Length of the flight's end that is fitted [s].
        delay: Known delay of the samples [s]: a sample seen at time t was taken at t - delay.
        extended: The flight's references go on beyond T_fl (:func:`extend_late`), as
            :func:`planned_states` continues the plan. Without (the paper's references stop
            at T_fl and the leg stops dead) the plan says nothing of the motion after T_fl:
            only the samples up to T_fl are fitted and a later contact keeps its sample.
        late_window: How long past T_fl the extended references go on [s]; the same
            rule then holds from ``T_fl + late_window`` on.
    """

    def __init__(self, window: float | None = None, delay: float = 0.0,
                 extended: bool = False, late_window: float = LATE_WINDOW) -> None:
        self.window = float(window if window is not None else FILTER_WINDOW)
        self.delay = float(delay)
        self.extended = bool(extended)
        self.late_window = float(late_window) if self.extended else 0.0
        self._times: list[float] = []
        self._rows: list[np.ndarray] = []
        self._last_q: np.ndarray | None = None
        #: Set by :meth:`stop` until the next :meth:`reset`.
        self.stopped = False

    def reset(self) -> None:
        """Forget the samples (a new flight starts)."""
        self._times.clear()
        self._rows.clear()
        self._last_q = None
        self.stopped = False

    def stop(self) -> None:
        """The flight no longer follows its plan (a replan): take its touch-down as sampled.

        The fit is of the deviations from the flight plan; after a push replanned the
        rest of the flight they are the push's, and the fitted touch-down state (up to
        150 mm off in the step after a +6 N s push at 10 % of the flight) is not the robot's.
        """
        self.stopped = True

    def add(self, obs: Observation) -> None:
        """Record a flight observation (a sample seen again is recorded once)."""
        if self._last_q is not None and obs.q is self._last_q:
            return
        self._last_q = obs.q
        self._times.append(float(obs.time) - self.delay)
        self._rows.append(_paper_state(np.asarray(obs.q), np.asarray(obs.v)))

    @property
    def samples(self) -> int:
        """Number of distinct samples recorded since the last reset."""
        return len(self._times)

    def estimate(
        self, plan: FlightPlan, takeoff_time: float, time: float, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """The state at the contact from the flight's samples, and the contact instant.

        The contact happened between the flight's last sample and the touch-down sample
        (taken at ``time``): at the first instant of that interval where the fitted foot is
        as low as the touch-down sample's foot (the sample itself for the foothold's height),
        so the state is the flight's, before any ground force, as the impact model needs.
        With too few samples, ``(q, v, time)`` is returned as measured.

        Args:
            plan: The flight flown (its phase time 0 is ``takeoff_time``).
            takeoff_time: Controller time of the take-off [s].
            time: When the touch-down sample was taken [s].
            q: The touch-down sample's configuration.
            v: Its velocity.
        """
        times = np.asarray(self._times)
        keep = (times >= time - self.window) & (times < time)
        moving = plan.T_fl + self.late_window  # the references end (held from there on)
        keep &= times - takeoff_time <= moving
        if time - takeoff_time > moving + HELD_LATENESS:
            return q, v, time  # the leg stopped: the plan says nothing of the motion since
        if self.stopped or int(keep.sum()) < MIN_FIT_SAMPLES or not math.isfinite(time):
            return q, v, time
        phase = times[keep] - takeoff_time
        deviation = np.asarray(self._rows)[keep] - planned_states(plan, phase,
                                                                 self.late_window)
        # a polynomial through each coordinate's deviation, centred for conditioning
        centre = float(phase.mean())
        powers = np.arange(FIT_DEGREE + 1)
        basis = (phase - centre)[:, None] ** powers
        coefficients, *_ = np.linalg.lstsq(basis, deviation, rcond=None)
        if not _noisy(basis, deviation, coefficients):
            return q, v, time  # a noiseless sample is exact, the fit is not
        candidates = np.linspace(float(phase[-1]), time - takeoff_time, 11)
        rows = planned_states(plan, candidates, self.late_window) + (
            (candidates - centre)[:, None] ** powers
        ) @ coefficients
        below = np.flatnonzero(rows[:, 1] <= float(q[1]))
        pick = int(below[0]) if below.size else candidates.size - 1
        estimate_q, estimate_v = _from_paper(rows[pick])
        return estimate_q, estimate_v, float(candidates[pick]) + takeoff_time
