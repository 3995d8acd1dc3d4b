"""One feasibility evaluation = one candidate hop: plan it, then check it by inverse dynamics.

A candidate is a flight (take-off shape, touch-down shape, nu, lambda, delta, touch-down foot
motion, clearance target) and the stance before it, which starts from the previous hop's
touch-down (the previous hop has the same shapes and foot motion, and its own objectives;
by default the same objectives: steady state). The evaluation

1. plans the flight with :func:`~pinhop.planning.flight.plan_flight` (and the previous one
   when its objectives differ);
2. evaluates each flight on a Chebyshev grid in normalised time: the corrected steer
   functions (eqs. 20-21), theta3 by spectral integration of eq. (16), its rate and
   acceleration, the foot from the COG parabola, and the knee and hip torques by planar
   Newton-Euler (the foot is massless and free, so the COG falls with g);
3. predicts the touch-down impact (section 3.3: the foot stops, Pinocchio's joint-space
   mass matrix, the same algebra as ``impulseDynamics``) and the post-impact accelerations
   with the touch-down torques held (as :func:`~pinhop.planning.impact.post_impact_acceleration`);
4. plans the stance between them (T_st from eq. 28, quintics in theta12, theta23, theta1 as
   :func:`~pinhop.planning.stance.plan_stance`) and evaluates its inverse dynamics on the
   grid (torques and ground reaction as :func:`~pinhop.planning.limits.stance_wrenches`);
5. checks every constraint of :mod:`pinhop.feasibility.constraints` sample by sample.

Steps 2-5 are numpy over (candidates x samples): a chunk of candidates costs one
``plan_flight`` each plus a few hundred array operations for the whole chunk, which is
what makes thousands of evaluations per second per core possible. The tests check each step
against the planning module's own functions (Pinocchio RNEA, ``impulseDynamics``,
``check_stance_limits``) and the planned flights against ``FlightPlan``'s evaluators.

Hop time runs from -T_st (the previous touch-down) through 0 (take-off) to T_fl (this
touch-down). Planning failures are results (status ``planning_failed`` with the planner's
message), never exceptions.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.polynomial import chebyshev as _cheb

from pinhop.errors import ConfigurationError, PinhopError
from pinhop.feasibility.constraints import CONSTRAINTS, PHASES, FeasibilityLimits
from pinhop.model import analytic
from pinhop.model.coordinates import Shape
from pinhop.model.robot import Robot, load_robot
from pinhop.planning.flight import (
    Clearance,
    FlightSettings,
    FootMotion,
    HopObjective,
    KickFactors,
    plan_flight,
)
from pinhop.planning.pullup import correction_profile
from pinhop.planning.sequence import HopSpec

#: Grid points per phase (Chebyshev-Lobatto in normalised time, clustered at both ends
#: where impact, lift-off and touch-down happen). Peaks between points are missed by at
#: most ~0.2 % of their value (tests/feasibility compare with 201-sample checks).
SAMPLES = 41

#: The candidate's input columns (SI units, radians). ``clearance_time`` is t*/T_fl;
#: ``previous_*`` NaN means "the same as this hop" (steady state).
INPUT_COLUMNS: tuple[str, ...] = (
    "velocity",
    "step_length",
    "step_height",
    "takeoff_theta12",
    "takeoff_theta23",
    "takeoff_theta3",
    "touchdown_theta12",
    "touchdown_theta23",
    "touchdown_theta3",
    "foot_xdot",
    "foot_ydot",
    "foot_xddot",
    "foot_yddot",
    "clearance_height",
    "clearance_time",
    "previous_velocity",
    "previous_step_length",
    "previous_step_height",
)

#: The plan's key figures stored with each evaluation (NaN when not planned).
FIGURE_COLUMNS: tuple[str, ...] = (
    "T_fl",  # flight time, eq. (12) [s]
    "T_st",  # stance time before the flight, eq. (28) [s]
    "mu_G",  # angular momentum about the COG in flight [kg m^2/s]
    "theta3dot_td",  # touch-down body rate [rad/s]
    "hop_height",  # COG rise, eq. (14) [m]
    "foot_apex",  # highest planned foot height above the take-off foot [m]
    "flight_passes",  # theta3dot_td iterations
    "impact_px",  # ground percussion at touch-down, X [N s]
    "impact_py",  # ground percussion at touch-down, Y [N s] (> 0: pushes)
    "impact_friction_ratio",  # |P_x| / P_y at touch-down [-]
    "peak_torque_ankle",  # [N m]
    "peak_torque_knee",
    "peak_torque_hip",
    "peak_speed_knee",  # [rad/s]
    "peak_speed_hip",
    "zmp_min",  # ZMP range in the stance, ahead of the ankle [m]
    "zmp_max",
    "friction_peak",  # largest |R_x| / R_y in the stance [-]
)

STATUS_FEASIBLE, STATUS_INFEASIBLE, STATUS_FAILED = "feasible", "infeasible", "planning_failed"

_MARGINS = tuple(f"margin_{name}" for name in CONSTRAINTS)
_K = {name: k for k, name in enumerate(CONSTRAINTS)}


@dataclass(frozen=True)
class Candidate:
    """One candidate hop. SI units, radians.

    Attributes:
        objective: nu, lambda, delta of the flight.
        takeoff: Shape at take-off.
        touchdown: Shape at touch-down.
        foot_motion: Touch-down foot velocity and acceleration (None: the planner's default,
            section 4.1's -1 m/s, 0, 0, -2 g).
        clearance: Foot pull-up target (None: 0.05 m at T_fl/2).
        previous: The previous hop's objectives, which set the stance before this flight
            (None: the same as ``objective``, steady state).
    """

    objective: HopObjective
    takeoff: Shape
    touchdown: Shape
    foot_motion: FootMotion | KickFactors | None = None
    clearance: Clearance | None = None
    previous: HopObjective | None = None

    @classmethod
    def from_spec(cls, spec: HopSpec, previous: HopSpec | None = None) -> Candidate:
        """The candidate of a :class:`HopSpec`, with the previous hop's objectives."""
        return cls(
            spec.objective,
            spec.takeoff,
            spec.touchdown,
            spec.foot_motion,
            spec.clearance,
            None if previous is None else previous.objective,
        )


def candidate_columns(candidates: list[Candidate], gravity: float) -> dict[str, np.ndarray]:
    """The input columns of ``candidates`` (see :data:`INPUT_COLUMNS`).

    Kick factors need the plan to resolve; they are refused here (use :class:`FootMotion`).
    """
    rows = []
    for c in candidates:
        motion = c.foot_motion
        if motion is None:
            motion = FootMotion(-1.0, 0.0, 0.0, -2.0 * gravity)
        if not isinstance(motion, FootMotion):
            raise ConfigurationError(
                "feasibility candidates take the foot motion as FootMotion (absolute), "
                f"got {type(motion).__name__}"
            )
        motion = motion.resolved(gravity)  # FootMotion(): -2 g of the robot
        clearance = c.clearance if c.clearance is not None else Clearance()
        when = clearance.time
        if when is None or when == "midpoint":
            frac = 0.5
        elif isinstance(when, str):
            raise ConfigurationError("feasibility candidates take t* as a fraction of T_fl")
        else:
            frac = float(when)
        prev = c.previous
        o = c.objective
        rows.append((
            o.velocity, o.step_length, o.step_height,
            c.takeoff.theta12, c.takeoff.theta23, c.takeoff.theta3,
            c.touchdown.theta12, c.touchdown.theta23, c.touchdown.theta3,
            motion.xdot, motion.ydot, motion.xddot, motion.yddot,
            clearance.foot_height, frac,
            math.nan if prev is None else prev.velocity,
            math.nan if prev is None else prev.step_length,
            math.nan if prev is None else prev.step_height,
        ))
    data = np.array(rows, dtype=float).reshape(len(rows), len(INPUT_COLUMNS))
    return {name: data[:, k].copy() for k, name in enumerate(INPUT_COLUMNS)}


@dataclass(frozen=True)
class Binding:
    """The binding constraint of an evaluation: where and when, by how much.

    Attributes:
        constraint: Constraint name (see :mod:`pinhop.feasibility.constraints`), or
            ``"planning"`` when the planner could not plan the hop.
        phase: "stance" (before the flight), "flight" or "impact" (at touch-down).
        time: Hop time of the (first) violation or of the tightest sample [s]: -T_st..0 is
            the stance before take-off, 0..T_fl the flight.
        margin: Its normalised margin (negative: violated).
    """

    constraint: str
    phase: str
    time: float
    margin: float


@dataclass(frozen=True)
class Evaluation:
    """The result of one evaluation.

    Attributes:
        feasible: Every constraint holds at every sample.
        status: "feasible", "infeasible" or "planning_failed".
        binding: For an infeasible hop the first violated constraint along the hop; for a
            feasible one the tightest; for a planning failure "planning" (or "flight_time").
        margins: Normalised margin of each constraint (NaN where not evaluated).
        figures: The plan's key figures (:data:`FIGURE_COLUMNS`).
        cause: The planner's message for a planning failure, else "".
    """

    feasible: bool
    status: str
    binding: Binding
    margins: dict[str, float]
    figures: dict[str, float]
    cause: str = ""

    @property
    def violations(self) -> dict[str, float]:
        """The violated constraints and their margins, worst first."""
        bad = {k: v for k, v in self.margins.items() if v < 0.0}
        return dict(sorted(bad.items(), key=lambda kv: kv[1]))

    def line(self) -> str:
        """One line: what binds, by how much, where and when."""
        b = self.binding
        if self.status == STATUS_FAILED:
            return f"the hop cannot be planned ({b.constraint}): {self.cause}"
        when = f"t = {b.time:+.4f} s" if math.isfinite(b.time) else "t = ?"
        if self.feasible:
            return (
                f"feasible; tightest {b.constraint} (margin {b.margin:.3f}) in the {b.phase} "
                f"at {when}"
            )
        others = [k for k in self.violations if k != b.constraint]
        also = f"; also violated: {', '.join(others)}" if others else ""
        return (
            f"infeasible: {b.constraint} violated by {-b.margin:.3g} (normalised margin "
            f"{b.margin:.3g}) in the {b.phase} at hop {when}{also}"
        )

    @classmethod
    def from_row(cls, row: dict[str, Any]) -> Evaluation:
        """The evaluation stored in one table row (a mapping of column -> value)."""
        return cls(
            feasible=bool(row["feasible"]),
            status=str(row["status"]),
            binding=Binding(
                str(row["binding"]), str(row["binding_phase"]), float(row["binding_time"]),
                float(row["binding_margin"]),
            ),
            margins={name: float(row[f"margin_{name}"]) for name in CONSTRAINTS},
            figures={name: float(row[name]) for name in FIGURE_COLUMNS},
            cause=str(row["cause"]),
        )


# ---------------------------------------------------------------------------------------------
# Grids


def _lobatto(n: int) -> np.ndarray:
    """Chebyshev-Lobatto points on [0, 1], ascending."""
    return 0.5 * (1.0 - np.cos(np.pi * np.arange(n) / (n - 1)))


def _cumulative_integration(n: int) -> np.ndarray:
    """Matrix C with (C @ g)_j = integral from 0 to s_j of the interpolant of g (spectral)."""
    x = 2.0 * _lobatto(n) - 1.0
    vander = _cheb.chebvander(x, n - 1)
    integral = np.empty((n, n))
    for k in range(n):
        unit = np.zeros(n)
        unit[k] = 1.0
        integral[:, k] = _cheb.chebval(x, _cheb.chebint(unit, lbnd=-1.0))
    return 0.5 * integral @ np.linalg.inv(vander)


def _quintic_bases(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(6, N) matrices: sum_k c_k B[k] = x(s), dx/ds, d2x/ds2 of x = sum c_k s^k."""
    k = np.arange(6)[:, None]
    p0 = s[None, :] ** k
    p1 = np.zeros_like(p0)
    p1[1:] = k[1:] * s[None, :] ** (k[1:] - 1)
    p2 = np.zeros_like(p0)
    p2[2:] = k[2:] * (k[2:] - 1) * s[None, :] ** (k[2:] - 2)
    return p0, p1, p2


def _quintic_coefficients(x0, v0, a0, x1, v1, a1, duration):  # noqa: ANN001, ANN202
    """Quintic coefficients in s = t/T, arrays (..., 6).

    The closed form of :meth:`~pinhop.planning.polynomials.QuinticPolynomial.from_boundary`,
    vectorised.
    """
    T = duration
    c0, c1, c2 = x0, v0 * T, 0.5 * a0 * T * T
    r0 = x1 - (c0 + c1 + c2)
    r1 = v1 * T - (c1 + 2 * c2)
    r2 = a1 * T * T - 2 * c2
    return np.stack(
        (
            c0, c1, c2,
            10 * r0 - 4 * r1 + 0.5 * r2, -15 * r0 + 7 * r1 - r2, 6 * r0 - 3 * r1 + 0.5 * r2,
        ),
        axis=-1,
    )


def _cross(rx, ry, fx, fy):  # noqa: ANN001, ANN202
    return rx * fy - ry * fx


# ---------------------------------------------------------------------------------------------
# The evaluator


@dataclass
class _Flights:
    """Planned flights, as arrays over (flights,) and (flights, samples)."""

    T: np.ndarray
    nu: np.ndarray
    ang: np.ndarray  # (3, F, N) absolute angles theta1, theta2, theta3
    rate: np.ndarray  # (3, F, N)
    acc: np.ndarray  # (3, F, N)
    z: np.ndarray  # (2, F, N) theta12, theta23
    zd: np.ndarray  # (2, F, N)
    zdd: np.ndarray  # (2, F, N)
    tau: np.ndarray  # (3, F, N) ankle (residual, ~0), knee, hip torques
    foot: np.ndarray  # (2, F, N) foot position relative to the take-off foot
    foot_velocity_td: np.ndarray  # (2, F)
    cog_offset: np.ndarray  # (2, F, N) G - F
    extras: dict[str, np.ndarray] = field(default_factory=dict)


class Evaluator:
    """Evaluates candidate hops for one robot; the model data is built once and reused.

    It keeps Pinocchio data and scratch arrays: use one per thread (:func:`evaluator_for`).

    Args:
        robot: The robot (default :func:`load_robot`).
        limits: The limits (default :meth:`FeasibilityLimits.from_robot`).
        samples: Grid points per phase.
    """

    def __init__(
        self,
        robot: Robot | None = None,
        limits: FeasibilityLimits | None = None,
        samples: int = SAMPLES,
    ) -> None:
        self.robot = load_robot() if robot is None else robot
        self.limits = FeasibilityLimits.from_robot(self.robot) if limits is None else limits
        if not (isinstance(samples, int) and samples >= 9):
            raise ConfigurationError(f"samples must be an integer >= 9, got {samples!r}")
        self.samples = samples
        p = self.robot.params
        self.params = p
        self._data = self.robot.create_data()
        # the planner checks neither joint ranges nor the ground here: the evaluation does,
        # with margins (a planning exception would hide them)
        self._settings = FlightSettings(ground_tolerance=1e3)
        self._s = _lobatto(samples)
        self._integrate = _cumulative_integration(samples)
        self._bases = _quintic_bases(self._s)
        l1, l2, l3 = (link.length for link in p.links)
        self._lengths = (l1, l2, l3)
        # COM of link i from the foot: sum_j L[i, j] e_j (e_j: unit vector of theta_j)
        self._L = np.array([
            [p.alpha * l1, 0.0, 0.0],
            [l1, p.upper_leg.com_ratio * l2, 0.0],
            [l1, l2, p.body.com_ratio * l3],
        ])
        self._m = np.array([link.mass for link in p.links])
        self._I = np.array([link.inertia for link in p.links])
        self._M = float(self._m.sum())
        self._g = float(p.gravity)

    # -- public --------------------------------------------------------------------------

    def evaluate(
        self, candidate: Candidate | HopSpec, previous: HopSpec | None = None
    ) -> Evaluation:
        """Evaluate one candidate (or a :class:`HopSpec` with its previous hop)."""
        if isinstance(candidate, HopSpec):
            candidate = Candidate.from_spec(candidate, previous)
        if not isinstance(candidate, Candidate):
            raise ConfigurationError(f"evaluate needs a Candidate or HopSpec, got {candidate!r}")
        motion, clearance = candidate.foot_motion, candidate.clearance
        if isinstance(motion, KickFactors) or (clearance is not None and clearance.time == "apex"):
            # kick factors and the COG-apex t* depend on the plan: resolve them with it
            try:
                plan = plan_flight(
                    self.params, candidate.objective, candidate.takeoff, candidate.touchdown,
                    motion, clearance, self._settings,
                )
            except PinhopError as exc:
                return _failed_evaluation("planning", "flight", str(exc))
            if clearance is not None and clearance.time == "apex":
                clearance = Clearance(clearance.foot_height, plan.t_star / plan.T_fl)
            candidate = Candidate(
                candidate.objective, candidate.takeoff, candidate.touchdown, plan.foot_motion,
                clearance, candidate.previous,
            )
        columns = candidate_columns([candidate], self.params.gravity)
        out = self.evaluate_columns(columns)
        return Evaluation.from_row({k: v[0] for k, v in out.items()})

    def evaluate_columns(self, columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Evaluate a batch given as input columns; returns input and result columns.

        Args:
            columns: One array per name of :data:`INPUT_COLUMNS`, all of one length B.

        Returns:
            The input columns followed by the result columns (see :mod:`.table`).
        """
        missing = [name for name in INPUT_COLUMNS if name not in columns]
        if missing:
            raise ConfigurationError(f"evaluation input lacks column(s) {', '.join(missing)}")
        inputs = {name: np.asarray(columns[name], dtype=float) for name in INPUT_COLUMNS}
        n = inputs["velocity"].size
        if any(v.shape != (n,) for v in inputs.values()):
            raise ConfigurationError("evaluation input columns must be 1-D and of one length")
        return {**inputs, **self._evaluate(inputs, n)}

    # -- the pipeline ----------------------------------------------------------------------

    def _evaluate(self, x: dict[str, np.ndarray], n: int) -> dict[str, np.ndarray]:
        margins = np.full((len(CONSTRAINTS), n), np.nan)
        figures = {name: np.full(n, np.nan) for name in FIGURE_COLUMNS}
        status = np.full(n, STATUS_FAILED, dtype=object)
        binding = np.full(n, "planning", dtype=object)
        phase = np.full(n, "flight", dtype=object)
        btime = np.full(n, np.nan)
        bmargin = np.full(n, np.nan)
        cause = np.full(n, "", dtype=object)

        steady = np.isnan(x["previous_velocity"])
        prev = {
            k: np.where(steady, x[k], x[f"previous_{k}"])
            for k in ("velocity", "step_length", "step_height")
        }
        # eq. (12): the touch-down COG must be ahead of the take-off COG
        p = self.params
        xg_to = np.asarray(analytic.cog_offset(
            p, x["takeoff_theta12"], x["takeoff_theta23"], x["takeoff_theta3"]
        )[0])
        xg_td = x["step_length"] + np.asarray(analytic.cog_offset(
            p, x["touchdown_theta12"], x["touchdown_theta23"], x["touchdown_theta3"]
        )[0])
        scale = np.maximum(np.abs(x["step_length"]), 1e-3)
        margins[_K["flight_time"]] = (xg_td - xg_to) / scale

        # plan the flights: this hop's, and the previous hop's where it differs
        plans: list[Any] = []
        own = np.full(n, -1)
        before = np.full(n, -1)
        for i in range(n):
            if margins[_K["flight_time"], i] <= 0.0:
                binding[i] = "flight_time"
                bmargin[i] = margins[_K["flight_time"], i]
                btime[i] = 0.0
                cause[i] = (
                    f"the touch-down COG is not ahead of the take-off COG "
                    f"(X_G^td - X_G^to = {xg_td[i] - xg_to[i]:.4g} m), eq. (12)"
                )
                continue
            try:
                own[i] = len(plans)
                plans.append(self._plan(x, i, x["velocity"][i], x["step_length"][i],
                                        x["step_height"][i]))
                if steady[i]:
                    before[i] = own[i]
                else:
                    before[i] = len(plans)
                    plans.append(self._plan(x, i, prev["velocity"][i], prev["step_length"][i],
                                            prev["step_height"][i]))
            except PinhopError as exc:
                which = "previous hop" if own[i] >= 0 and len(plans) > own[i] else ""
                del plans[own[i]:]
                own[i] = before[i] = -1
                cause[i] = f"{which}: {exc}" if which else str(exc)
                phase[i] = "stance" if which else "flight"
        ok = np.flatnonzero(own >= 0)
        if ok.size:
            self._check(x, ok, plans, own[ok], before[ok], prev, margins, figures)
            m = margins[:, ok]
            ts, ph = self._binding_times
            feasible = np.all(np.nan_to_num(m, nan=1.0) >= 0.0, axis=0)
            status[ok] = np.where(feasible, STATUS_FEASIBLE, STATUS_INFEASIBLE)
            # infeasible: the first violation along the hop (ties: the worst); feasible: the
            # tightest constraint
            first_time = np.where(np.nan_to_num(m, nan=1.0) < 0.0, self._first_violation, np.inf)
            key = np.where(feasible[None, :], np.nan_to_num(m, nan=np.inf), first_time)
            tie = np.where(feasible[None, :], 0.0, np.nan_to_num(m, nan=np.inf))
            order = np.lexsort((tie, key), axis=0)[0]
            cols = np.arange(ok.size)
            binding[ok] = np.array(CONSTRAINTS, dtype=object)[order]
            bmargin[ok] = m[order, cols]
            btime[ok] = np.where(feasible, ts[order, cols], self._first_violation[order, cols])
            phase[ok] = np.where(
                feasible, np.array(PHASES, dtype=object)[ph[order, cols]],
                np.array(PHASES, dtype=object)[self._first_phase[order, cols]],
            )
        min_margin = np.full(n, np.nan)
        if ok.size:
            min_margin[ok] = np.nanmin(margins[:, ok], axis=0)
        failed = np.flatnonzero(own < 0)
        min_margin[failed] = np.where(np.isnan(bmargin[failed]), -np.inf, bmargin[failed])
        out: dict[str, np.ndarray] = {
            "feasible": status == STATUS_FEASIBLE,
            "status": status.astype(str),
            "binding": binding.astype(str),
            "binding_phase": phase.astype(str),
            "binding_time": btime,
            "binding_margin": bmargin,
            "min_margin": min_margin,
            "cause": cause.astype(str),
        }
        for k, name in enumerate(_MARGINS):
            out[name] = margins[k]
        out.update(figures)
        return out

    def _plan(self, x: dict[str, np.ndarray], i: int, nu: float, lam: float, delta: float) -> Any:
        frac = float(x["clearance_time"][i])
        return plan_flight(
            self.params,
            HopObjective(float(nu), float(lam), float(delta)),
            Shape(float(x["takeoff_theta12"][i]), float(x["takeoff_theta23"][i]),
                  float(x["takeoff_theta3"][i])),
            Shape(float(x["touchdown_theta12"][i]), float(x["touchdown_theta23"][i]),
                  float(x["touchdown_theta3"][i])),
            FootMotion(float(x["foot_xdot"][i]), float(x["foot_ydot"][i]),
                       float(x["foot_xddot"][i]), float(x["foot_yddot"][i])),
            Clearance(float(x["clearance_height"][i]), None if frac == 0.5 else frac),
            self._settings,
        )

    # -- flights ---------------------------------------------------------------------------

    def _flights(self, plans: list[Any]) -> _Flights:
        p = self.params
        T = np.array([pl.T_fl for pl in plans])
        nu = np.array([pl.objective.velocity for pl in plans])
        mu = np.array([pl.mu_G for pl in plans])[:, None]
        coef = np.array(
            [(*pl.theta12_polynomial.coefficients, *pl.theta23_polynomial.coefficients)
             for pl in plans]
        ).reshape(len(plans), 2, 6)
        gains = np.array([(pl.K12, pl.K23) for pl in plans])  # (F, 2)
        s_star = np.array([pl.t_star / pl.T_fl for pl in plans])[:, None]
        th3_0 = np.array([pl.takeoff_shape.theta3 for pl in plans])[:, None]
        ydot0 = np.array([pl.Ydot_G_to for pl in plans])[:, None]
        s = self._s
        b0, b1, b2 = self._bases
        # eqs. (20)-(21)'s profile in normalised time, one t* per flight (broadcast)
        star: Any = s_star
        f: list[Any] = [correction_profile(s[None, :], 1.0, star, d) for d in (0, 1, 2)]
        Tc = T[:, None]
        # eqs. (20)-(21): (2, F, N)
        z = np.einsum("fjk,kn->jfn", coef, b0) + gains.T[:, :, None] * f[0][None]
        zd = (np.einsum("fjk,kn->jfn", coef, b1) + gains.T[:, :, None] * f[1][None]) / Tc
        zdd = (np.einsum("fjk,kn->jfn", coef, b2) + gains.T[:, :, None] * f[2][None]) / (Tc * Tc)
        z12, z23 = z
        th3d = analytic.theta3_rate(p, mu, z12, z23, zd[0], zd[1])  # eq. (16)
        th3 = th3_0 + Tc * (th3d @ self._integrate.T)  # eq. (17), spectral
        a3, a23, a12 = analytic.momentum_coefficients(p, z12, z23)
        (g3a, g3b), (g23a, g23b), (g12a, g12b) = analytic.momentum_coefficient_gradients(
            p, z12, z23
        )
        th3dd = (  # d/dt of eq. (16), mu_G constant
            a23 * zdd[1] + a12 * zdd[0] + (g23a * zd[0] + g23b * zd[1]) * zd[1]
            + (g12a * zd[0] + g12b * zd[1]) * zd[0] - (g3a * zd[0] + g3b * zd[1]) * th3d
        ) / a3
        ang = np.stack((th3 - z23 - z12, th3 - z23, th3))
        rate = np.stack((th3d - zd[1] - zd[0], th3d - zd[1], th3d))
        acc = np.stack((th3dd - zdd[1] - zdd[0], th3dd - zdd[1], th3dd))
        rel, rel_v, rel_a = self._links(ang, rate, acc)
        m, M, g = self._m, self._M, self._g
        cog = np.einsum("i,ijfn->jfn", m, rel) / M  # (2, F, N): G - F
        cog_v = np.einsum("i,ijfn->jfn", m, rel_v) / M
        cog_a = np.einsum("i,ijfn->jfn", m, rel_a) / M
        # the COG on its parabola (eqs. 10-11), the foot below it; the foot falls as G does
        t = Tc * s[None, :]
        g_x = cog[0][:, :1] + nu[:, None] * t
        g_y = cog[1][:, :1] + ydot0 * t - 0.5 * g * t * t
        foot = np.stack((g_x - cog[0], g_y - cog[1]))
        foot_v_td = np.stack((nu - cog_v[0][:, -1], (ydot0[:, 0] - g * T) - cog_v[1][:, -1]))
        a_foot = np.stack((-cog_a[0], -g - cog_a[1]))
        tau = self._torques(ang, acc, rel, rel_a, a_foot)
        return _Flights(T, nu, ang, rate, acc, z, zd, zdd, tau, foot, foot_v_td, cog)

    def _links(self, ang: np.ndarray, rate: np.ndarray, acc: np.ndarray) -> tuple:
        """Link COM positions, velocities, accelerations relative to the foot: (3, 2, ...)."""
        c, s = np.cos(ang), np.sin(ang)
        L = self._L
        pos = np.stack((np.einsum("ij,j...->i...", L, c), np.einsum("ij,j...->i...", L, s)), 1)
        vel = np.stack(
            (np.einsum("ij,j...->i...", L, -rate * s), np.einsum("ij,j...->i...", L, rate * c)), 1
        )
        w2 = rate * rate
        accel = np.stack((
            np.einsum("ij,j...->i...", L, -acc * s - w2 * c),
            np.einsum("ij,j...->i...", L, acc * c - w2 * s),
        ), 1)
        return pos, vel, accel

    def _torques(self, ang, acc, rel, rel_a, a_foot):  # noqa: ANN001, ANN202
        """(tau_A, tau_knee, tau_hip) by planar Newton-Euler, and the ground reaction.

        ``a_foot`` (2, ...) is the foot's acceleration (0 in stance). Returns (3, ...)
        torques; the reaction is ``self._last_reaction`` (2, ...).
        """
        l1, l2, _ = self._lengths
        m, inertia, g = self._m, self._I, self._g
        fx = m[:, None, None] * (a_foot[0][None] + rel_a[:, 0])  # (3, ...) per link
        fy = m[:, None, None] * (a_foot[1][None] + rel_a[:, 1] + g)
        c, s = np.cos(ang), np.sin(ang)
        kx, ky = l1 * c[0], l1 * s[0]
        hx, hy = kx + l2 * c[1], ky + l2 * s[1]
        spin = inertia[:, None, None] * acc
        hip = spin[2] + _cross(rel[2, 0] - hx, rel[2, 1] - hy, fx[2], fy[2])
        knee = hip + spin[1] + _cross(rel[1, 0] - kx, rel[1, 1] - ky, fx[1], fy[1]) + _cross(
            hx - kx, hy - ky, fx[2], fy[2]
        )
        ankle = spin.sum(0) + _cross(rel[:, 0], rel[:, 1], fx, fy).sum(0)
        self._last_reaction = np.stack((fx.sum(0), fy.sum(0)))
        return np.stack((ankle, knee, hip))

    # -- impact and stance -----------------------------------------------------------------

    def _impacts(self, fl: _Flights) -> dict[str, np.ndarray]:
        """Touch-down impact of each flight and the post-impact accelerations (torques held)."""
        model, data = self.robot.model, self._data
        th1, th12, th23 = fl.ang[0][:, -1], fl.z[0][:, -1], fl.z[1][:, -1]
        c1, s1 = np.cos(th1), np.sin(th1)
        vx, vy = fl.foot_velocity_td
        nf = th1.size
        v_minus = np.stack((c1 * vx + s1 * vy, -s1 * vx + c1 * vy, fl.rate[0][:, -1],
                            fl.zd[0][:, -1], fl.zd[1][:, -1]), 1)
        q = np.stack((np.zeros(nf), np.zeros(nf), c1, s1, th12, th23), 1)
        mass = np.empty((nf, 5, 5))
        for k in range(nf):
            mass[k] = pin.crba(model, data, q[k])
        upper = np.triu(np.ones((5, 5), dtype=bool))
        mass = np.where(upper, mass, np.swapaxes(mass, 1, 2))
        # the foot stops: v+[0:2] = 0, the joint-space momentum of rows 2:5 is conserved
        m22, m21, m11, m12 = mass[:, 2:, 2:], mass[:, 2:, :2], mass[:, :2, :2], mass[:, :2, 2:]
        vl = v_minus[:, :2, None]
        dv = np.linalg.solve(m22, m21 @ vl)
        v_plus = np.zeros_like(v_minus)
        v_plus[:, 2:] = v_minus[:, 2:] + dv[:, :, 0]
        local = (m12 @ dv - m11 @ vl)[:, :, 0]  # R(theta1)^T P_F
        p_x = c1 * local[:, 0] - s1 * local[:, 1]
        p_y = s1 * local[:, 0] + c1 * local[:, 1]
        # post-impact accelerations with the touch-down knee and hip torques held, ankle 0
        bias = np.empty((nf, 5))
        for k in range(nf):
            bias[k] = pin.nonLinearEffects(model, data, q[k], v_plus[k])
        tau = np.zeros((nf, 3))
        tau[:, 1:] = fl.tau[1:, :, -1].T
        a_plus = np.linalg.solve(m22, (tau - bias[:, 2:])[:, :, None])[:, :, 0]
        return {"v_plus": v_plus, "a_plus": a_plus, "p_x": p_x, "p_y": p_y, "q": q,
                "v_minus": v_minus}

    def _check(self, x, ok, plans, own, before, prev, margins, figures) -> None:  # noqa: ANN001
        s = self._s
        n_s = s.size
        fl = self._flights(plans)
        imp = self._impacts(fl)
        lim = self.limits
        p = self.params
        M, g = self._M, self._g
        B = ok.size
        nu = x["velocity"][ok]
        lam = x["step_length"][ok]
        delta = x["step_height"][ok]
        nu_prev = prev["velocity"][ok]

        # -- the stance before the flight: previous touch-down -> this take-off ----------
        xg_td = fl.cog_offset[0][before, -1]  # foothold at the origin
        xg_to = fl.cog_offset[0][own, 0]
        T_st = (xg_to - xg_td) / (0.5 * (nu_prev + nu))  # eq. (28)
        period = np.maximum(np.abs(lam), 1e-3) / nu
        margins[_K["stance_time"], ok] = T_st / period
        good = T_st > 0.0
        Ts = np.where(good, T_st, 1.0)[:, None]
        vp, ap = imp["v_plus"][before], imp["a_plus"][before]
        th1_start = fl.ang[0][before, -1]
        th1_end = fl.ang[0][own, 0]
        th1_end = th1_end + 2 * np.pi * np.round((th1_start - th1_end) / (2 * np.pi))
        start = np.stack((  # (3 joints: theta12, theta23, theta1) x (x, v, a)
            np.stack((fl.z[0][before, -1], vp[:, 3], ap[:, 1])),
            np.stack((fl.z[1][before, -1], vp[:, 4], ap[:, 2])),
            np.stack((th1_start, vp[:, 2], ap[:, 0])),
        ))
        end = np.stack((
            np.stack((fl.z[0][own, 0], fl.zd[0][own, 0], fl.zdd[0][own, 0])),
            np.stack((fl.z[1][own, 0], fl.zd[1][own, 0], fl.zdd[1][own, 0])),
            np.stack((th1_end, fl.rate[0][own, 0], fl.acc[0][own, 0])),
        ))
        coef = _quintic_coefficients(  # (3, B, 6)
            start[:, 0], start[:, 1], start[:, 2], end[:, 0], end[:, 1], end[:, 2],
            Ts[:, 0][None],
        )
        b0, b1, b2 = self._bases
        q_st = coef @ b0
        qd_st = (coef @ b1) / Ts[None]
        qdd_st = (coef @ b2) / (Ts * Ts)[None]
        t12, t23, t1 = q_st
        ang = np.stack((t1, t1 + t12, t1 + t12 + t23))
        rate = np.stack((qd_st[2], qd_st[2] + qd_st[0], qd_st[2] + qd_st[0] + qd_st[1]))
        acc = np.stack((qdd_st[2], qdd_st[2] + qdd_st[0], qdd_st[2] + qdd_st[0] + qdd_st[1]))
        rel, _, rel_a = self._links(ang, rate, acc)
        tau_st = self._torques(ang, acc, rel, rel_a, np.zeros((2, B, n_s)))
        r_x, r_y = self._last_reaction
        joint_rates_st = np.stack((qd_st[2], qd_st[0], qd_st[1]))  # ankle, knee, hip

        # -- slacks over the hop's samples: [stance (n_s), flight (n_s), impact (1)] ------
        total = 2 * n_s + 1
        slack = np.full((len(CONSTRAINTS), B, total), np.nan)
        st, flt, hit = slice(0, n_s), slice(n_s, 2 * n_s), total - 1
        weight = M * g
        loaded = r_y[:, :-1] > 1e-9 * weight  # the last sample is the lift-off (0/0)
        with np.errstate(divide="ignore", invalid="ignore"):
            zmp = np.where(loaded, tau_st[0][:, :-1] / r_y[:, :-1], np.nan)
            ratio = np.where(loaded, np.abs(r_x[:, :-1]) / r_y[:, :-1], np.nan)
            normal = r_y[:, :-1] / (1.0 - s[None, :-1]) / weight
        l_f1, l_f2, f = p.toe_length, p.heel_length, lim.friction
        slack[_K["zmp_toe"], :, : n_s - 1] = (l_f1 - zmp) / l_f1
        slack[_K["zmp_heel"], :, : n_s - 1] = (zmp + l_f2) / l_f2
        slack[_K["friction"], :, : n_s - 1] = (f - ratio) / f
        slack[_K["normal_force"], :, : n_s - 1] = normal
        for j, joint in enumerate(("ankle", "knee", "hip")):
            t_lim, v_lim, p_lim = lim.torque[j], lim.speed[j], lim.power[j]
            slack[_K[f"{joint}_torque"], :, st] = 1.0 - np.abs(tau_st[j]) / t_lim
            slack[_K[f"{joint}_speed"], :, st] = 1.0 - np.abs(joint_rates_st[j]) / v_lim
            power_st = np.abs(tau_st[j] * joint_rates_st[j])
            slack[_K[f"{joint}_power"], :, st] = 1.0 - power_st / p_lim
            if j == 0:
                continue  # the ankle drives nothing in flight
            tau_f = fl.tau[j][own]
            rate_f = fl.zd[j - 1][own]
            slack[_K[f"{joint}_torque"], :, flt] = 1.0 - np.abs(tau_f) / t_lim
            slack[_K[f"{joint}_speed"], :, flt] = 1.0 - np.abs(rate_f) / v_lim
            slack[_K[f"{joint}_power"], :, flt] = 1.0 - np.abs(tau_f * rate_f) / p_lim
        for j, (name, (lo, hi)) in enumerate((("knee_range", lim.knee_range),
                                               ("hip_range", lim.hip_range))):
            half = 0.5 * (hi - lo)
            for part, values in ((st, q_st[j]), (flt, fl.z[j][own])):
                slack[_K[name], :, part] = np.minimum(values - lo, hi - values) / half
        l1, l2, _ = self._lengths
        knee_h = l1 * np.sin(ang[0])
        hip_h = knee_h + l2 * np.sin(ang[1])
        slack[_K["leg_clearance"], :, st] = np.minimum(knee_h, hip_h) / l1
        # the foot above the terrain: the take-off level, then the foothold's behind the edge
        fx, fy = fl.foot[0][own], fl.foot[1][own]
        edge = (lam - lim.edge_setback)[:, None]
        terrain = np.where((delta[:, None] != 0.0) & (fx >= edge), delta[:, None], 0.0)
        tol = lim.ground_tolerance
        slack[_K["foot_clearance"], :, flt] = (fy - terrain + tol) / tol
        p_y = imp["p_y"][own]
        p_x = imp["p_x"][own]
        slack[_K["impact_percussion"], :, hit] = p_y / (M * nu)
        with np.errstate(divide="ignore", invalid="ignore"):
            slack[_K["impact_friction"], :, hit] = np.where(
                p_y > 0.0, (f - np.abs(p_x) / p_y) / f, np.nan
            )
        # a stance with T_st <= 0 cannot be planned: nothing in it is evaluated
        slack[:, ~good, :n_s] = np.nan
        slack[_K["stance_time"], :, 0] = T_st / period

        T_fl = fl.T[own]
        times = np.empty((B, total))
        times[:, st] = (s[None, :] - 1.0) * np.where(good, T_st, 0.0)[:, None]
        times[:, flt] = s[None, :] * T_fl[:, None]
        times[:, hit] = T_fl
        phase_of = np.concatenate((np.zeros(n_s, int), np.ones(n_s, int), [2]))
        with np.errstate(invalid="ignore"):
            filled = np.where(np.isnan(slack), np.inf, slack)
            worst = np.argmin(filled, axis=2)  # (K, B)
            value = np.take_along_axis(filled, worst[:, :, None], 2)[:, :, 0]
            violated = slack < 0.0
            first = np.argmax(violated, axis=2)
        value = np.where(np.isinf(value), np.nan, value)
        keep_time = np.broadcast_to(times[None], slack.shape)
        self._binding_times = (
            np.take_along_axis(keep_time, worst[:, :, None], 2)[:, :, 0], phase_of[worst]
        )
        self._first_violation = np.take_along_axis(keep_time, first[:, :, None], 2)[:, :, 0]
        self._first_phase = phase_of[first]
        k_ft = _K["flight_time"]
        flight_time = margins[k_ft, ok]
        margins[:, ok] = value
        margins[k_ft, ok] = flight_time
        self._binding_times[0][k_ft] = 0.0
        self._binding_times[1][k_ft] = 1
        self._first_violation[k_ft] = 0.0
        self._first_phase[k_ft] = 1

        # -- key figures ----------------------------------------------------------------
        sel = {name: figures[name] for name in FIGURE_COLUMNS}
        sel["T_fl"][ok] = T_fl
        sel["T_st"][ok] = T_st
        sel["mu_G"][ok] = [plans[k].mu_G for k in own]
        sel["theta3dot_td"][ok] = [plans[k].theta3dot_td for k in own]
        sel["hop_height"][ok] = [plans[k].hop_height for k in own]
        sel["foot_apex"][ok] = np.max(fy, axis=1)
        sel["flight_passes"][ok] = [plans[k].passes for k in own]
        sel["impact_px"][ok] = p_x
        sel["impact_py"][ok] = p_y
        with np.errstate(divide="ignore", invalid="ignore"):
            sel["impact_friction_ratio"][ok] = np.abs(p_x) / p_y
            masked_zmp = np.where(good[:, None], zmp, np.nan)
            masked_ratio = np.where(good[:, None], ratio, np.nan)
        all_nan = np.all(np.isnan(masked_zmp), axis=1)
        safe_zmp = np.where(all_nan[:, None], 0.0, masked_zmp)
        sel["zmp_min"][ok] = np.where(all_nan, np.nan, np.nanmin(safe_zmp, axis=1))
        sel["zmp_max"][ok] = np.where(all_nan, np.nan, np.nanmax(safe_zmp, axis=1))
        safe_ratio = np.where(all_nan[:, None], 0.0, masked_ratio)
        sel["friction_peak"][ok] = np.where(all_nan, np.nan, np.nanmax(safe_ratio, axis=1))
        peak_st = np.where(good[None, :], np.max(np.abs(tau_st), axis=2), np.nan)
        sel["peak_torque_ankle"][ok] = peak_st[0]
        sel["peak_torque_knee"][ok] = np.fmax(peak_st[1], np.max(np.abs(fl.tau[1][own]), axis=1))
        sel["peak_torque_hip"][ok] = np.fmax(peak_st[2], np.max(np.abs(fl.tau[2][own]), axis=1))
        peak_v = np.where(good[None, :], np.max(np.abs(joint_rates_st), axis=2), np.nan)
        sel["peak_speed_knee"][ok] = np.fmax(peak_v[1], np.max(np.abs(fl.zd[0][own]), axis=1))
        sel["peak_speed_hip"][ok] = np.fmax(peak_v[2], np.max(np.abs(fl.zd[1][own]), axis=1))
        # for the tests and the guard: the last batch's arrays
        self.last = {
            "flights": fl, "impacts": imp, "own": own, "before": before, "stance_coef": coef,
            "stance_torques": tau_st, "stance_reaction": np.stack((r_x, r_y)), "T_st": T_st,
            "times": times,
        }


def _failed_evaluation(constraint: str, phase: str, cause: str) -> Evaluation:
    nan = math.nan
    return Evaluation(
        feasible=False,
        status=STATUS_FAILED,
        binding=Binding(constraint, phase, nan, nan),
        margins={name: nan for name in CONSTRAINTS},
        figures={name: nan for name in FIGURE_COLUMNS},
        cause=cause,
    )


_EVALUATORS = threading.local()


def evaluator_for(robot: Robot | None = None, limits: FeasibilityLimits | None = None) -> Evaluator:
    """A cached :class:`Evaluator` (one per robot object and limits) for this thread.

    An Evaluator holds Pinocchio data and scratch state: threads never share one.
    """
    cache: dict[tuple, Evaluator] = getattr(_EVALUATORS, "cache", None) or {}
    _EVALUATORS.cache = cache
    key = (id(robot), limits)
    entry = cache.get(key)
    if entry is not None and (robot is None or entry.robot is robot):
        return entry
    if len(cache) > 16:
        cache.clear()
    entry = cache[key] = Evaluator(robot, limits)
    return entry


def evaluate(
    candidate: Candidate | HopSpec,
    robot: Robot | None = None,
    limits: FeasibilityLimits | None = None,
    previous: HopSpec | None = None,
) -> Evaluation:
    """Evaluate one candidate hop (see the module docstring).

    Args:
        candidate: The candidate, or a :class:`HopSpec`.
        robot: The robot (default :func:`load_robot`, cached).
        limits: The limits (default the robot's).
        previous: With a HopSpec: the previous hop (None: steady state).

    Returns:
        The evaluation; a planning failure is a result, not an exception.
    """
    return evaluator_for(robot, limits).evaluate(candidate, previous)


__all__ = [
    "Binding",
    "Candidate",
    "Evaluation",
    "Evaluator",
    "FIGURE_COLUMNS",
    "INPUT_COLUMNS",
    "evaluate",
    "evaluator_for",
]
