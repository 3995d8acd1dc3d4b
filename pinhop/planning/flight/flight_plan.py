"""The flight plan: everything the robot does in one flight, evaluated at any time."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from pinhop.errors import ConfigurationError
from pinhop.model import analytic
from pinhop.model.coordinates import Shape, paper_to_a, paper_to_q, paper_to_v
from pinhop.model.robot import RobotParameters
from pinhop.planning.flight.compiled import takeoff_angles
from pinhop.planning.flight.grids import (
    DENSE_NODES,
    DENSE_WEIGHTS,
    PIECE_UNIT_NODES,
    PIECE_UNIT_WEIGHTS,
)
from pinhop.planning.flight.inputs import FootMotion, HopObjective
from pinhop.planning.flight.outputs import FlightBoundary, FlightPass, FlightSamples
from pinhop.planning.flight.storing import storing_init
from pinhop.planning.polynomials import BoundaryState, QuinticPolynomial, evaluate_together
from pinhop.planning.pullup import correction_profiles


def as_time_array(t: float | np.ndarray, duration: float) -> np.ndarray:
    """``t`` as a float array, checked to lie in [0, T_fl] (up to rounding)."""
    arr = np.asarray(t, dtype=float)
    # min and max propagate NaN and reach +-inf, so two reductions check all three conditions
    if arr.size and not (
        arr.min() >= -1e-12 * duration and arr.max() <= duration * (1.0 + 1e-12)
    ):
        raise ConfigurationError(f"flight times must lie in [0, T_fl = {duration:.6g} s]")
    return arr


@storing_init
@dataclass(frozen=True, eq=False)
class FlightPlan:
    """The result of :func:`plan_flight`: everything the robot does in one flight phase.

    All methods taking ``t`` are vectorised over arrays of times in [0, T_fl].

    Names: the paper's symbol wherever the paper has one (``T_fl``, ``Ydot_G_to``, ``mu_G``,
    ``theta3dot_td``, ``K12``, ``K23``, ``t_star``; the house style), English for what the
    paper leaves unnamed (``foot_apex``, ``residual``, ...). Each symbol also reads under an
    English alias (:attr:`flight_time`, :attr:`takeoff_vertical_cog_velocity`,
    :attr:`angular_momentum`, :attr:`touchdown_body_rate`, :attr:`pullup_gains`,
    :attr:`clearance_time`).

    Attributes:
        objective: The objectives planned for.
        takeoff_shape: Take-off shape (theta3 is reached exactly).
        touchdown_shape: Desired touch-down shape (theta3 reached within ``residual``).
        takeoff_foot: (x0, y0), foot position at take-off [m].
        foot_motion: Touch-down foot velocity and acceleration used (resolved kick factors).
        T_fl: Flight time, eq. (12) [s].
        Ydot_G_to: Vertical COG velocity at take-off, eq. (13) [m/s].
        hop_height: COG rise above its take-off height, eq. (14) [m] (0 if the COG leaves
            downwards: its highest point is then the take-off).
        mu_G: Angular momentum about the COG, eq. (9) [kg m^2/s].
        theta3dot_td: Touch-down body rate of the final pass [rad/s].
        K12: Knee pull-up gain [rad].
        K23: Hip pull-up gain [rad].
        t_star: Time of the clearance point [s].
        foot_target: Absolute foot height targeted at t* [m].
        theta3_touchdown_real: theta3 at T_fl integrated along the plan, eq. (17) [rad].
        residual: theta3_touchdown_real - touchdown_shape.theta3 [rad].
        passes: Number of passes (plans evaluated).
        converged: |residual| < the settings' tolerance.
        history: One :class:`FlightPass` per pass.
        foot_apex: Highest foot height over the flight [m].
        foot_apex_time: When it is reached [s].
        foot_min: Lowest foot height over the flight [m].
        foot_min_time: When it is reached [s].
        theta12_polynomial: Uncorrected knee quintic theta12^fl(t).
        theta23_polynomial: Uncorrected hip quintic theta23^fl(t).
        params: Robot parameters planned with.
    """

    objective: HopObjective
    takeoff_shape: Shape
    touchdown_shape: Shape
    takeoff_foot: tuple[float, float]
    foot_motion: FootMotion
    T_fl: float
    Ydot_G_to: float
    hop_height: float
    mu_G: float
    theta3dot_td: float
    K12: float
    K23: float
    t_star: float
    foot_target: float
    theta3_touchdown_real: float
    residual: float
    passes: int
    converged: bool
    history: tuple[FlightPass, ...]
    foot_apex: float
    foot_apex_time: float
    foot_min: float
    foot_min_time: float
    theta12_polynomial: QuinticPolynomial
    theta23_polynomial: QuinticPolynomial
    params: RobotParameters
    cog_takeoff: tuple[float, float]

    # -- trajectories --------------------------------------------------------------------
    #
    # The public methods check ``t`` once and call the unchecked evaluators below. Results on
    # the last time array seen are memoised per plan: the controller asks for the angles,
    # their derivatives, theta3 and the foot on one grid, and the foot needs the angles and
    # theta3 (a 24-node quadrature per time) again. Callers get copies of memoised arrays.
    # The evaluators also take one Python float (boundary states): the same arithmetic as on
    # an array of one time, without numpy's per-operation cost on 0-d arrays.

    def _memo(self, t: np.ndarray) -> dict[tuple[str, int], object]:
        """The memo of results on ``t`` (a checked float array), emptied when ``t`` changes."""
        key = (t.shape, t.tobytes())
        entry = self.__dict__.get("_evaluation_memo")
        if entry is None or entry[0] != key:
            entry = (key, {})
            self.__dict__["_evaluation_memo"] = entry
        return entry[1]

    def _corrected_angles(
        self, t: np.ndarray | float, derivatives: tuple[int, ...]
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Eqs. (20)-(21) at checked times ``t`` for each order in ``derivatives``, not memoised."""
        profiles = correction_profiles(t, self.T_fl, self.t_star, derivatives)
        knee = self.theta12_polynomial.evaluate_orders(t, derivatives)
        hip = self.theta23_polynomial.evaluate_orders(t, derivatives)
        K12, K23 = self.K12, self.K23
        return [
            (x12 + K12 * f, x23 + K23 * f)  # type: ignore[misc]
            for x12, x23, f in zip(knee, hip, profiles, strict=True)
        ]

    def _angles_on(
        self, t: np.ndarray | float, memo: dict, derivative: int
    ) -> tuple[np.ndarray, np.ndarray]:
        key = ("angles", derivative)
        out = memo.get(key)
        if out is None:
            out = memo[key] = self._corrected_angles(t, (derivative,))[0]
        return out  # type: ignore[return-value]

    def _theta3_on(self, t: np.ndarray | float, memo: dict, derivative: int) -> Any:
        key = ("theta3", derivative)
        out: Any = memo.get(key)
        if out is not None:
            return out
        if derivative == 0 and not isinstance(t, np.ndarray) and t == 0.0:
            out = self.takeoff_shape.theta3  # the integral from 0 to 0 (take-off state)
        elif derivative == 0:
            one = not isinstance(t, np.ndarray)
            # one time (a boundary state): the nodes laid out as for an array of one time
            tq = (np.array([[t]]) if one else np.asarray(t)[..., None]) * DENSE_NODES
            (z12, z23), (zd12, zd23) = self._corrected_angles(tq, (0, 1))
            rate = analytic.theta3_rate(self.params, self.mu_G, z12, z23, zd12, zd23)  # eq. (16)
            integral: Any = rate @ DENSE_WEIGHTS
            out = self.takeoff_shape.theta3 + t * (integral[0] if one else integral)
        elif derivative == 1:
            z12, z23 = self._angles_on(t, memo, 0)
            zd12, zd23 = self._angles_on(t, memo, 1)
            out = analytic.theta3_rate(self.params, self.mu_G, z12, z23, zd12, zd23)  # eq. (16)
        elif derivative == 2:
            z12, z23 = self._angles_on(t, memo, 0)
            zd12, zd23 = self._angles_on(t, memo, 1)
            rate = self._theta3_on(t, memo, 1)
            zdd12, zdd23 = self._angles_on(t, memo, 2)
            out = analytic.theta3_acceleration(  # d/dt of eq. (16) with mu_G constant (eq. 6)
                analytic.momentum_constants(self.params), rate, z12, z23, zd12, zd23, zdd12,
                zdd23, memo.get(("coefficients", 0)),  # (those of eq. 3, if at hand)
            )
        else:
            raise ValueError(f"derivative must be 0, 1 or 2, got {derivative}")
        memo[key] = out
        return out

    def _cog_on(self, t: np.ndarray | float, derivative: int) -> tuple[Any, Any]:
        g = self.params.gravity
        nu = self.objective.velocity
        if derivative == 0:
            return (
                self.cog_takeoff[0] + nu * t,
                self.cog_takeoff[1] + self.Ydot_G_to * t - 0.5 * g * t * t,
            )
        if not isinstance(t, np.ndarray) and derivative in (1, 2):
            return (nu, self.Ydot_G_to - g * t) if derivative == 1 else (0.0, -g)
        if derivative == 1:
            return np.full_like(t, nu), self.Ydot_G_to - g * t
        if derivative == 2:
            return np.zeros_like(t), np.full_like(t, -g)
        raise ValueError(f"derivative must be 0, 1 or 2, got {derivative}")

    def _foot_on(
        self, t: np.ndarray | float, memo: dict, derivative: int
    ) -> tuple[np.ndarray, np.ndarray]:
        key = ("foot", derivative)
        out = memo.get(key)
        if out is not None:
            return out  # type: ignore[return-value]
        z12, z23 = self._angles_on(t, memo, 0)
        th3 = self._theta3_on(t, memo, 0)
        gx, gy = self._cog_on(t, derivative)
        if derivative == 0:
            dx, dy = analytic.cog_offset(self.params, z12, z23, th3)
        else:
            zd12, zd23 = self._angles_on(t, memo, 1)
            th3d = self._theta3_on(t, memo, 1)
            if derivative == 1:
                dx, dy = analytic.cog_velocity(
                    self.params, z12, z23, th3, 0.0, 0.0, zd12, zd23, th3d
                )
            else:
                zdd12, zdd23 = self._angles_on(t, memo, 2)
                dx, dy = analytic.cog_acceleration(
                    self.params, z12, z23, th3, zd12, zd23, th3d, 0.0, 0.0, zdd12, zdd23,
                    self._theta3_on(t, memo, 2),
                )
        out = memo[key] = (gx - dx, gy - dy)
        return out

    # -- English aliases of the paper's symbols ------------------------------------------

    @property
    def flight_time(self) -> float:
        """:attr:`T_fl`, the flight time of eq. (12) [s]."""
        return self.T_fl

    @property
    def takeoff_vertical_cog_velocity(self) -> float:
        """:attr:`Ydot_G_to`, the COG's vertical take-off velocity of eq. (13) [m/s]."""
        return self.Ydot_G_to

    @property
    def angular_momentum(self) -> float:
        """:attr:`mu_G`, the angular momentum about the COG [kg m^2/s]."""
        return self.mu_G

    @property
    def touchdown_body_rate(self) -> float:
        """:attr:`theta3dot_td`, the touch-down body rate of the final pass [rad/s]."""
        return self.theta3dot_td

    @property
    def pullup_gains(self) -> tuple[float, float]:
        """(:attr:`K12`, :attr:`K23`), the foot pull-up gains [rad]."""
        return self.K12, self.K23

    @property
    def clearance_time(self) -> float:
        """:attr:`t_star`, the time of the clearance point [s]."""
        return self.t_star

    def knee_hip_angles(
        self, t: float | np.ndarray, derivative: int = 0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Knee and hip: the corrected steer functions (zeta12, zeta23) of eqs. (20)-(21).

        Two joints, not the three (ankle, knee, hip) of a command: in flight the ankle
        angle theta1 follows from theta3 (:meth:`theta3`).

        Args:
            t: Time(s) in [0, T_fl] [s].
            derivative: 0, 1 or 2 [rad, rad/s, rad/s^2].
        """
        t = as_time_array(t, self.T_fl)
        z12, z23 = self._angles_on(t, self._memo(t), derivative)
        return np.array(z12), np.array(z23)

    def joint_angles(
        self, t: float | np.ndarray, derivative: int = 0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Deprecated alias of :meth:`knee_hip_angles` (one release): (knee, hip) only."""
        warnings.warn(
            "FlightPlan.joint_angles is deprecated: use knee_hip_angles (it returns "
            "(knee, hip), not the (ankle, knee, hip) of a command)",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.knee_hip_angles(t, derivative)

    def theta3(self, t: float | np.ndarray, derivative: int = 0) -> np.ndarray:
        """Body angle theta3 along the plan, eqs. (16)-(17), or its first two derivatives.

        The angle integrates eq. (16) from 0 to each t with a 24-node Gauss-Legendre rule
        (about 1e-13 rad on section 4.1-like flights); the rate is eq. (16) itself and the
        acceleration its exact time derivative.

        Args:
            t: Time(s) in [0, T_fl] [s].
            derivative: 0, 1 or 2 [rad, rad/s, rad/s^2].
        """
        t = as_time_array(t, self.T_fl)
        out = self._theta3_on(t, self._memo(t), derivative)
        if derivative == 0 and not isinstance(out, np.ndarray):
            return out  # a numpy scalar for one time given as a number
        return np.array(out)

    def sample(
        self,
        times: np.ndarray,
        orders: tuple[int, ...] = (0, 1, 2),
        foot: tuple[int, ...] = (2,),
    ) -> FlightSamples:
        """The plan on an ascending grid in one pass (what a tracking controller tabulates).

        The corrected angles zeta12, zeta23 (eqs. 20-21) with theta3 (eqs. 16-17) for each
        derivative order in ``orders``, and the foot point for each order in ``foot``.
        theta3 is integrated piece by piece between consecutive grid times (a 3-node
        Gauss-Legendre rule per piece, summed; the first time by :meth:`theta3`'s rule),
        which on a grid of millisecond steps agrees with :meth:`theta3` to round-off (~1e-13
        rad) at a fraction of its cost.

        Args:
            times: Ascending times in [0, T_fl] [s], shape (n,).
            orders: Derivative orders (0, 1, 2) of the angles to return.
            foot: Derivative orders (0, 1, 2) of the foot point to return.
        """
        t = as_time_array(times, self.T_fl)
        if t.ndim != 1 or t.size == 0 or (t.size > 1 and not np.all(np.diff(t) >= 0.0)):
            raise ConfigurationError("FlightPlan.sample needs a 1-D ascending array of times")
        return self.sample_grid(t, orders, foot)

    def sample_grid(
        self,
        t: np.ndarray,
        orders: tuple[int, ...] = (0, 1, 2),
        foot: tuple[int, ...] = (2,),
    ) -> FlightSamples:
        """:meth:`sample` on a grid the caller vouches for (the controller's hot path).

        ``t``: a 1-D ascending float array in [0, T_fl] (e.g. ``numpy.linspace(0, T_fl,
        n)``), not checked; :meth:`sample` checks any other grid and calls this.
        """
        t0 = float(t[0])
        base = self.takeoff_shape.theta3 if t0 == 0.0 else float(self._theta3_on(t0, {}, 0))
        widths = np.diff(t)
        nodes = (t[:-1, None] + widths[:, None] * PIECE_UNIT_NODES).ravel()
        n = t.size
        # eqs. (20)-(21) at the grid and the nodes at once: one small matrix product per order
        angles = self._angles_by_basis(np.concatenate((t, nodes)), max(orders, default=1))
        # eq. (3)'s coefficients and eq. (16) at the grid and the nodes at once
        k = analytic.momentum_constants(self.params)
        coefficients = analytic.momentum_coefficients_of(k, angles[0][0], angles[0][1])
        rates = analytic.theta3_rate_of(
            k, self.mu_G, angles[0][0], angles[0][1], angles[1][0], angles[1][1], coefficients
        )
        theta3 = np.empty_like(t)
        theta3[0] = 0.0
        np.cumsum(widths * (rates[n:].reshape(n - 1, -1) @ PIECE_UNIT_WEIGHTS), out=theta3[1:])
        theta3 += base
        memo: dict = {
            ("theta3", 0): theta3,
            ("theta3", 1): rates[:n],
            ("coefficients", 0): tuple(x[:n] for x in coefficients),
        }
        for d, rows in enumerate(angles):
            memo[("angles", d)] = (rows[0, :n], rows[1, :n])
        out = []
        for d in orders:
            z12d, z23d = self._angles_on(t, memo, d)
            out.append(np.stack((z12d, z23d, self._theta3_on(t, memo, d))))
        feet = []
        for d in foot:
            x, y = self._foot_on(t, memo, d)
            feet.append((np.asarray(x), np.asarray(y)))
        return FlightSamples(t, tuple(out), tuple(feet))

    def _angles_by_basis(self, t: np.ndarray, top: int) -> list[np.ndarray]:
        """Eqs. (20)-(21) and their derivatives up to ``top`` (>= 1) at ``t``, as (2, n) rows.

        The quintics through their power basis (one product for both joints per order), the
        pull-up profile through :func:`~pinhop.planning.pullup.correction_profiles`.
        """
        orders = tuple(range(max(top, 1) + 1))
        values = evaluate_together(
            (self.theta12_polynomial, self.theta23_polynomial), t, orders
        )
        gains = np.array(((self.K12,), (self.K23,)))
        profiles = correction_profiles(t, self.T_fl, self.t_star, orders)
        return [v + gains * f for v, f in zip(values, profiles, strict=True)]

    def cog(self, t: float | np.ndarray, derivative: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Global COG (X_G, Y_G) on its parabola, eqs. (10)-(11), or its derivatives (7)-(8)."""
        return self._cog_on(as_time_array(t, self.T_fl), derivative)

    def foot(self, t: float | np.ndarray, derivative: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Foot point F (X_F, Y_F) along the plan (G minus eqs. (1)-(2)), or its derivatives."""
        t = as_time_array(t, self.T_fl)
        x, y = self._foot_on(t, self._memo(t), derivative)
        return np.array(x), np.array(y)

    # -- boundary states -----------------------------------------------------------------

    def _boundary_memo(self, t: float) -> dict:
        """A private memo (the caller's grid memo stays in place) with the angles at ``t``."""
        angles = self._corrected_angles(t, (0, 1, 2))  # (one pass of the shared powers)
        return {("angles", d): pair for d, pair in enumerate(angles)}

    def _boundary(self, time: float) -> FlightBoundary:
        # The evaluators on a Python float: the same arithmetic as on an array of one time,
        # without numpy's per-operation overhead (except for the 24 quadrature nodes).
        t = float(time)
        memo = self._boundary_memo(t)

        def pair(xy: tuple[np.ndarray, np.ndarray]) -> tuple[float, float]:
            return float(xy[0]), float(xy[1])

        (p12, p23), (v12, v23), (a12, a23) = (
            pair(self._angles_on(t, memo, d)) for d in (0, 1, 2)
        )
        th3 = [float(self._theta3_on(t, memo, d)) for d in (0, 1, 2)]
        return FlightBoundary(
            time=time,
            theta12=BoundaryState(p12, v12, a12),
            theta23=BoundaryState(p23, v23, a23),
            theta3=BoundaryState(th3[0], th3[1], th3[2]),
            foot_position=pair(self._foot_on(t, memo, 0)),
            foot_velocity=pair(self._foot_on(t, memo, 1)),
            foot_acceleration=pair(self._foot_on(t, memo, 2)),
            cog_position=pair(self._cog_on(t, 0)),
            cog_velocity=pair(self._cog_on(t, 1)),
        )

    @cached_property
    def takeoff(self) -> FlightBoundary:
        """The planned state at take-off (t = 0)."""
        return self._boundary(0.0)

    @cached_property
    def touchdown(self) -> FlightBoundary:
        """The planned state at touch-down (t = T_fl), with the real (integrated) theta3."""
        return self._boundary(self.T_fl)

    @staticmethod
    def _q_v_a(b: FlightBoundary) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q = paper_to_q(
            b.theta12.position, b.theta23.position, b.theta3.position, *b.foot_position
        )
        v = paper_to_v(
            q, *b.foot_velocity, b.theta12.velocity, b.theta23.velocity, b.theta3.velocity
        )
        a = paper_to_a(
            q, v, *b.foot_acceleration,
            b.theta12.acceleration, b.theta23.acceleration, b.theta3.acceleration,
        )
        return q, v, a

    def takeoff_state_q_v_a(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pinocchio (q, v, a) at take-off: foot fixed (zero velocity and acceleration).

        The foot stands at :attr:`takeoff_foot` with zero velocity and acceleration, as the
        planner imposes (eqs. (7)-(9) and (4)-(6) at t = 0): exact values rather than what
        G's motion minus eqs. (1)-(2) leaves (~1e-16), which would otherwise decide whether a
        simulator starts the foot pressing on or lifting off the ground.
        """
        angles = takeoff_angles(self)  # the kernel's: the same bits (when built)
        if angles is None:
            memo = self._boundary_memo(0.0)
            z = [memo["angles", d] for d in (0, 1, 2)]
            angles = tuple(float(x) for x in (*(p[0] for p in z), *(p[1] for p in z), *(
                self._theta3_on(0.0, memo, d) for d in (0, 1, 2))))
        p12, v12, a12, p23, v23, a23, th3, th3d, th3dd = angles
        q = paper_to_q(p12, p23, th3, *self.takeoff_foot)
        v = paper_to_v(q, 0.0, 0.0, v12, v23, th3d)
        a = paper_to_a(q, v, 0.0, 0.0, a12, a23, th3dd)
        return q, v, a

    def touchdown_state_q_v_a(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pinocchio (q, v, a) just before touch-down, as the plan reaches it."""
        return self._q_v_a(self.touchdown)

    def summary(self) -> str:
        """A readable table of the plan's main numbers."""
        d = math.degrees
        rows = [
            ("T_fl", f"{self.T_fl:.6f}", "s", "eq. (12)"),
            ("Ydot_G_to", f"{self.Ydot_G_to:.6f}", "m/s", "eq. (13)"),
            ("hop_height", f"{self.hop_height:.6f}", "m", "eq. (14)"),
            ("mu_G", f"{self.mu_G:.6f}", "kg m^2/s", "eq. (9)"),
            ("theta3dot_td", f"{self.theta3dot_td:.6f}", "rad/s", "eq. (15) + updates"),
            ("K12", f"{d(self.K12):.3f}", "deg", "eqs. (26)-(27)"),
            ("K23", f"{d(self.K23):.3f}", "deg", "eqs. (26)-(27)"),
            ("t_star", f"{self.t_star:.6f}", "s", "clearance time"),
            ("theta3_td real", f"{d(self.theta3_touchdown_real):.6f}", "deg", "eq. (17)"),
            ("residual", f"{self.residual:.3e}", "rad", f"{self.passes} passes"),
            ("foot_apex", f"{self.foot_apex:.6f}", "m", f"at t = {self.foot_apex_time:.4f} s"),
            ("foot_min", f"{self.foot_min:.6f}", "m", f"at t = {self.foot_min_time:.4f} s"),
        ]
        width = max(len(r[0]) for r in rows)
        return "\n".join(f"{n:<{width}}  {v:>14} {u:<9} {c}" for n, v, u, c in rows)
