"""Oracle: the time steppers in pure Python (the compiled step's integrators, slowly).

The scheme below is what ``pinhop/sim/native/src/integrator.h`` computes; this module is the
Python implementation the simulator ran before, kept as the tests' reference.

Time steppers over Pinocchio's dynamics, with the stiff terms treated implicitly.

Why this scheme
---------------
Two terms of the closed loop are stiff: the actuators' PD (the knee's effective inertia in
flight is about 0.017 kg m^2, so an explicit damping ``kd`` is stable only for
``dt < 2 I / kd``: 1e-4 s already fails at kd = 340 N m s/rad) and the ground (k = 1e6 N/m on
the robot's 11.7 kg: omega ~ 290 rad/s; with the joints free the ankle's smallest effective
mass is about 0.16 kg, so the explicit ground damping c = 6.8e3 N s/m needs dt < 2 m / c =
5e-5 s: the naive baseline at 1e-4 s is not stable on the default ground). Everything
else (gravity, Coriolis, the configuration dependence of M) is smooth. So
:class:`LinearlyImplicitIntegrator` evaluates M(q) and h(q, v) once at the start of a step
and treats only the stiff generalized forces implicitly, linearised about the start:

    (M + s Theta (D + s/2 K)) dv = s (f(q, v) + s Theta g)               (1)
    v+ = v + dv,   q+ = q (+) s (v + dv / 2)    (pin.integrate)          (2)

with ``f = tau(q, v) + J^T F(q, v) - h(q, v)`` the start-of-step force,
``D = Kd + J^T C J`` and ``K = Kp + J^T K_c J`` (actuator gains on the actuated DOF, the
ground's linearised damping C and stiffness K_c mapped through the ankle Jacobian J), and
``g = Kp (v_ref - v) - J^T K_c J v`` the change of the stiff forces along the start
velocity (the servo interpolates its reference as ``q_ref + v_ref t``). ``Theta`` is a
diagonal of weights theta_j in [1/2, 1]: the stiff force of DOF j enters as
``theta_j F_end + (1 - theta_j) F_start`` with ``F_end = tau(q+, v+) + J^T F(q+, v+)``
linearised, for the position update (2).

* theta = 1 (backward Euler, L-stable) for the ground and every term in stance: stiff
  damped modes (the near-critical ground, the foot's 0.16 kg on its damper, joint modes
  coupled with the ground) decay without ringing. theta < 1 in stance was measured to make
  the section 4.1 convergence worse.
* In flight the only stiff terms are the joint PD, and theta_j = max(1/2, 1 - I_j /
  (s kd_j)) with I_j the joint's smallest effective inertia
  (:func:`effective_inertia_floor`): the trapezoidal rule (second order) while the damping
  mode is resolved (``s kd / I <= 2``), rising towards backward Euler for stiffer damping,
  so that mode is never over-corrected into a sign-alternating ringing (the trapezoidal
  rule's flaw at ``kd dt / I >> 1``). With the section 4.1 controller's flight gains this
  cut the knee's error at dt = 1e-3 s from 3.5e-3 rad to 3e-5 rad, and the first foothold's
  change when halving the step from 11 mm to 0.6 mm.

Properties, each checked by a test:

* Unconditionally stable for any gains and ground stiffness.
* Exact for constant accelerations: a ballistic drop of a rigid posture follows the exact
  parabola, so the touch-down event is found to round-off.
* First order in stance and for the smooth terms (M and h frozen over the step): the
  energy of a torque-free flight drifts by O(dt) (halving the step halves it; measured
  1.7e-2 J over 0.3 s at dt = 1e-3 s without the flight projection below, 6e-5 J with it),
  and so do mu_G and the COG parabola without the projection. The PD damping acts on the
  joint DOF only, an internal torque pair: it adds nothing to the root rows, so its
  implicit treatment does not break momentum conservation (the armature below is added to
  the joint DOF only in flight, the same internal modification); the drift is the
  explicit part's error. :class:`FlightInvariants` then projects a flight state back onto
  the exact COG parabola and constant mu_G (tests check both, projection on and off).
* Cheap: when the stiff terms are diagonal in ``v`` (joint PD, and the default isotropic
  ground k = k_t, c = c_t on flat ground, whose ``J^T K J`` block is ``k I`` in any
  rotation), the matrix of (1) is exactly ABA's with
  ``model.armature = s Theta (D + s/2 K)``: one ``pin.aba`` call per solve. Otherwise
  (anisotropic ground, sliding friction, whose linearisation is not symmetric) ``crba`` +
  ``nonLinearEffects`` + a dense 5 x 5 solve. The start-of-step quantities are kept by
  :meth:`prepare`, so :meth:`advance` can re-solve for any step length ``s``: the
  simulator uses that to locate touch-down and take-off as events (a root of the foot
  clearance or of the normal force in ``s``).
* Measured cost (bench/simulate.py): about 30 us per simulator step in Python, of which
  Pinocchio's calls are under 5 us; the rest is the Python around them.

:class:`SemiImplicitEulerIntegrator` is the naive baseline for ``bench/simulate.py``:
``a = ABA(q, v, tau + J^T F)`` with everything explicit, ``v+ = v + dt a``,
``q+ = q (+) dt v+``, at a fixed small step (1e-4 s), contacts found at the first step that
penetrates.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pinhop.errors import SimulationError
from pinhop.sim.inertia import effective_inertia_floor

from .ground import ContactLinearization


@dataclass(slots=True)
class ActuatorLaw:
    """Generalized actuator forces of one step, as the integrator needs them (size nv).

    ``tau(s) = torque + kp (rate s - dq(s)) - kd dv(s)`` for a displacement ``dq(s)`` and a
    velocity change ``dv(s)`` after a time ``s``: ``torque`` is the start-of-step torque and
    ``rate = v_ref - v``. Entries of unactuated DOF (and of a saturated ankle) have zero gains.

    Attributes:
        torque: Generalized torques at the start of the step [N m], shape (nv,).
        kp: Proportional gains per DOF [N m/rad], shape (nv,).
        kd: Derivative gains per DOF [N m s/rad], shape (nv,).
        rate: Reference rate minus current rate per DOF [rad/s], shape (nv,).
    """

    torque: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    rate: np.ndarray


def _add_ground_force(tau: np.ndarray, q: np.ndarray, force: np.ndarray) -> np.ndarray:
    """A copy of ``tau`` plus ``J^T F`` for a ground force ``F`` (world axes) at the ankle.

    The ankle is the root joint's origin: its world velocity is R(theta1) v[0:2], so
    ``J^T F = R^T F`` on v[0:2] (and nothing on the other DOF).
    """
    c, s = float(q[2]), float(q[3])
    fx, fy = float(force[0]), float(force[1])
    tau = tau.copy()
    tau[0] += c * fx + s * fy
    tau[1] += c * fy - s * fx
    return tau


class LinearlyImplicitIntegrator:
    """Linearly implicit step (equations (1)-(2) of the module doc) over Pinocchio's dynamics.

    See the module docstring for the scheme and its justification. Two solution paths give
    the same ``dv`` (a test checks it): when the stiff terms are diagonal in ``v`` (joint PD
    and an isotropic ground, k = k_t and c = c_t, the default), ``s D + s^2/2 K`` is passed
    to Pinocchio's ABA as the model's armature (one O(n) ABA call per solve); otherwise
    (anisotropic ground, sliding friction) ``crba`` + ``nonLinearEffects`` + a dense solve.
    The integrator works on its own copy of the model, so the armature never leaks.

    Args:
        model: Pinocchio model with a planar root joint at the contact point (the ankle).
    """

    name = "linearly-implicit"
    #: The simulator may locate contact events inside a step of this integrator.
    locates_events = True

    def __init__(self, model: pin.Model) -> None:
        self.model = pin.Model(model)
        self.model.armature = np.zeros(model.nv)
        self.data = self.model.createData()
        nv = model.nv
        self._q = np.zeros(model.nq)
        self._v = np.zeros(nv)
        self._kd = np.zeros(nv)
        self._kp = np.zeros(nv)
        self._tau = np.zeros(nv)
        self._g1 = np.zeros(nv)
        self._dense: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        self.inertia_floor = effective_inertia_floor(self.model)
        self._flight = True
        self._theta_cache: dict[tuple[float, ...], np.ndarray] = {}

    def weights(self, step: float, kd: np.ndarray) -> np.ndarray:
        """Implicitness theta per DOF for a step: ``max(1/2, 1 - I / (step kd))``.

        1/2 (trapezoidal, second order) while the actuator's damping mode is resolved
        (``step kd / I <= 2``), rising towards 1 (backward Euler) for stiffer damping so
        that the mode is never over-corrected into a sign-alternating ringing (at
        ``theta = 1 - I / (step kd)`` the mode is removed in one step); 1 on the root's
        translation (the ground). ``I`` is :attr:`inertia_floor`.
        """
        ratio = self.inertia_floor / np.maximum(step * kd, 1e-300)
        return 1.0 - np.minimum(0.5, ratio)

    def prepare(
        self,
        q: np.ndarray,
        v: np.ndarray,
        actuators: ActuatorLaw,
        contact: ContactLinearization | None,
    ) -> None:
        """Evaluate the start-of-step quantities of a step from ``(q, v)``.

        Args:
            q: Configuration (nq,).
            v: Velocity (nv,).
            actuators: Actuator torques and gains of the step.
            contact: Ground force linearised at the start state, or None in flight.
        """
        self._q = q
        self._v = v
        self._dense = None
        self._flight = contact is None
        kd = actuators.kd
        kp = actuators.kp
        tau = actuators.torque
        g1 = kp * actuators.rate
        if contact is not None:
            tau = _add_ground_force(tau, q, contact.force)
            stiff, damp = contact.stiffness, contact.damping
            if (
                stiff[0, 1] == 0.0
                and stiff[1, 0] == 0.0
                and damp[0, 1] == 0.0
                and damp[1, 0] == 0.0
                and stiff[0, 0] == stiff[1, 1]
                and damp[0, 0] == damp[1, 1]
            ):
                # Isotropic: R^T (k I) R = k I, diagonal in v.
                k_iso, c_iso = float(stiff[0, 0]), float(damp[0, 0])
                kp = kp.copy()
                kd = kd.copy()
                kp[0] += k_iso
                kp[1] += k_iso
                kd[0] += c_iso
                kd[1] += c_iso
                g1 = g1.copy()
                g1[0] -= k_iso * float(v[0])
                g1[1] -= k_iso * float(v[1])
            else:
                # J^T K J = R^T K R on the (0:2, 0:2) block, as J^T F = R^T F on v[0:2]
                c, s = float(q[2]), float(q[3])
                rot = np.array([[c, -s], [s, c]])
                k_local = rot.T @ stiff @ rot
                c_local = rot.T @ damp @ rot
                g1 = g1.copy()
                g1[:2] -= k_local @ v[:2]
                model, data = self.model, self.data
                model.armature = np.zeros(model.nv)
                mass = pin.crba(model, data, q).copy()
                h = pin.nonLinearEffects(model, data, q, v).copy()
                damping = np.diag(kd)
                stiffness = np.diag(kp)
                damping[:2, :2] += c_local
                stiffness[:2, :2] += k_local
                self._dense = (mass, damping, stiffness, tau - h)
        self._kd = kd
        self._kp = kp
        self._tau = tau
        self._g1 = g1

    def advance(self, step: float) -> tuple[np.ndarray, np.ndarray]:
        """State ``(q+, v+)`` after a step of length ``step`` [s] from the prepared state."""
        # Trapezoidal PD terms in flight only: in stance the joint modes couple with the
        # stiff ground (theta = 1 there); measured on section 4.1, theta < 1 in stance
        # too made the step-length convergence worse, not better.
        # (a scalar theta in stance: the same products as a vector of ones, fewer arrays)
        if self._flight:
            # the flight gains and step rarely change: cache theta * step by (step, kd)
            key = (step, *self._kd.tolist())
            cached = self._theta_cache.get(key)
            if cached is None:
                if len(self._theta_cache) > 64:
                    self._theta_cache.clear()
                cached = self.weights(step, self._kd) * step
                cached.flags.writeable = False
                self._theta_cache[key] = cached
            theta: np.ndarray | float = cached
        else:
            theta = step
        if self._dense is None:
            model = self.model
            model.armature = theta * (self._kd + (0.5 * step) * self._kp)
            dv = step * pin.aba(model, self.data, self._q, self._v, self._tau + theta * self._g1)
        else:
            mass, damping, stiffness, f0 = self._dense
            weights = theta[:, None] if isinstance(theta, np.ndarray) else theta
            matrix = mass + weights * (damping + (0.5 * step) * stiffness)
            dv = np.linalg.solve(matrix, step * f0 + step * theta * self._g1)
        v_next = self._v + dv
        q_next = pin.integrate(self.model, self._q, step * (self._v + 0.5 * dv))
        return q_next, v_next


class SemiImplicitEulerIntegrator:
    """Naive baseline: explicit forces, ``v+ = v + dt ABA(q, v, tau)``, ``q+ = q (+) dt v+``.

    Stable only for small steps (explicit PD and ground); used by the benchmark at 1e-4 s.

    Args:
        model: Pinocchio model with a planar root joint at the contact point.
    """

    name = "semi-implicit-euler"
    locates_events = False

    def __init__(self, model: pin.Model) -> None:
        self.model = pin.Model(model)
        self.model.armature = np.zeros(model.nv)
        self.data = self.model.createData()
        self._q = np.zeros(model.nq)
        self._v = np.zeros(model.nv)
        self._tau = np.zeros(model.nv)

    def prepare(
        self,
        q: np.ndarray,
        v: np.ndarray,
        actuators: ActuatorLaw,
        contact: ContactLinearization | None,
    ) -> None:
        """Store the start state and the explicit generalized force (see the class doc)."""
        self._q = q
        self._v = v
        tau = actuators.torque
        if contact is not None:
            tau = _add_ground_force(tau, q, contact.force)
        self._tau = tau

    def advance(self, step: float) -> tuple[np.ndarray, np.ndarray]:
        """State after a step of length ``step`` [s]."""
        acceleration = pin.aba(self.model, self.data, self._q, self._v, self._tau)
        v_next = self._v + step * acceleration
        q_next = pin.integrate(self.model, self._q, step * v_next)
        return q_next, v_next


Integrator = LinearlyImplicitIntegrator | SemiImplicitEulerIntegrator




class FlightInvariants:
    """Projection of a flight state onto the exact ballistic invariants.

    In flight the only external force is gravity, so the COG follows the parabola of its
    take-off state and the angular momentum about the COG is constant, whatever the joint
    torques. A first-order step violates both by O(dt) over a flight (measured: 0.3 mm of
    COG and 2e-4 kg m^2/s of mu_G at dt = 1e-3 s over 0.3 s). After each step the projection
    restores them exactly: the root twist ``v[0:3]`` is corrected so that the centroidal
    momentum ``A_G v`` (linear X, Y and angular Z rows) takes its exact value, and the root
    translation so that the COG sits on the parabola. The shape (joint angles and rates)
    is untouched: the correction is of the size of the integrator's error, O(dt^2) per
    step, and only removes the drift of quantities the dynamics conserve. It costs one
    ``ccrba`` and a 3 x 3 solve.

    Args:
        model: The robot's Pinocchio model (planar root).
    """

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.data = model.createData()
        self.mass = float(sum(inertia.mass for inertia in model.inertias))
        self.gravity = np.asarray(model.gravity.linear[:2], dtype=float).copy()
        self._t0 = 0.0
        self._com0 = np.zeros(2)
        self._vcom0 = np.zeros(2)
        self._mu = 0.0
        # a push's share over one step (pinhop.sim.disturbance): COG acceleration, mu rate
        self.extra = np.zeros(2)
        self.mu_rate = 0.0

    def start(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Record the invariants of the flight that starts at time ``t`` in state (q, v)."""
        ag = pin.ccrba(self.model, self.data, q, v)
        self._t0 = float(t)
        self._com0 = np.asarray(self.data.com[0][:2], dtype=float).copy()
        momentum = ag @ v
        self._vcom0 = momentum[:2] / self.mass
        self._mu = float(momentum[5])
        self.extra = np.zeros(2)
        self.mu_rate = 0.0

    def push(self, force: tuple[float, float], point: tuple[float, float]) -> None:
        """Give the invariants started at this step's start a push's share (force, point)."""
        fx, fy = force
        self.extra = np.array([fx / self.mass, fy / self.mass])
        cx, cy = self._com0.tolist()
        self.mu_rate = (point[0] - cx) * fy - (point[1] - cy) * fx

    def project(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The state at time ``t`` moved onto the exact COG parabola and momentum."""
        tau = float(t) - self._t0
        ag = pin.ccrba(self.model, self.data, q, v)
        hg = self.data.hg
        px, py, _ = hg.linear.tolist()
        mu = float(hg.angular[2])
        mass, (gx, gy) = self.mass, self.gravity.tolist()
        ax, ay = self.extra.tolist()
        gx, gy = gx + ax, gy + ay
        vx0, vy0 = self._vcom0.tolist()
        r0 = mass * (vx0 + gx * tau) - px
        r1 = mass * (vy0 + gy * tau) - py
        r2 = self._mu + self.mu_rate * tau - mu
        # Cramer's rule on the 3 x 3 block (rows: linear X, linear Y, angular Z; columns:
        # the root's vx, vy, theta1dot): faster than a LAPACK call at this size.
        rows = ag.tolist()
        a, b, c = rows[0][:3]
        d, e, f = rows[1][:3]
        g, h, i = rows[5][:3]
        co0, co1, co2 = e * i - f * h, f * g - d * i, d * h - e * g
        det = a * co0 + b * co1 + c * co2
        x0 = (r0 * co0 + b * (f * r2 - r1 * i) + c * (r1 * h - e * r2)) / det
        x1 = (a * (r1 * i - f * r2) + r0 * co1 + c * (d * r2 - r1 * g)) / det
        x2 = (a * (e * r2 - r1 * h) + b * (r1 * g - d * r2) + r0 * co2) / det
        com_x, com_y, _ = self.data.com[0].tolist()
        cx0, cy0 = self._com0.tolist()
        q = q.copy()
        v = v.copy()
        v[0] += x0
        v[1] += x1
        v[2] += x2
        q[0] += cx0 + (vx0 + 0.5 * gx * tau) * tau - com_x
        q[1] += cy0 + (vy0 + 0.5 * gy * tau) * tau - com_y
        return q, v


def locate_root(
    func: Callable[[float], float],
    upper: float,
    value_at_zero: float,
    value_at_upper: float,
    tolerance: float = 1e-12,
    max_iterations: int = 60,
) -> float:
    """Root of ``func`` in (0, upper] by the Illinois method (regula falsi, bracket kept).

    Args:
        func: Continuous function of the step length [s].
        upper: Right end of the bracket [s].
        value_at_zero: ``func(0)``, <= 0.
        value_at_upper: ``func(upper)``, > 0.
        tolerance: Width of the bracket at which to stop [s].
        max_iterations: Iteration cap (each costs one ``func`` call).

    Returns:
        The right end of the final bracket: the smallest step found at which the sign has
        changed (so the event has happened at the returned step).

    Raises:
        SimulationError: The values at the ends of the bracket do not change sign.
    """
    lo, hi = 0.0, upper
    f_lo, f_hi = value_at_zero, value_at_upper
    if not (math.isfinite(f_lo) and math.isfinite(f_hi)) or f_lo > 0.0 or f_hi <= 0.0:
        raise SimulationError(
            f"event location: no sign change over the step (f(0) = {f_lo:.3g}, "
            f"f({upper:.3g} s) = {f_hi:.3g})"
        )
    last = 0  # which end moved last: -1 lo, +1 hi (Illinois halves the stale end's value)
    for _ in range(max_iterations):
        if hi - lo <= tolerance:
            break
        mid = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        if not lo < mid < hi:
            mid = 0.5 * (lo + hi)
        f_mid = func(mid)
        if f_mid > 0.0:
            hi, f_hi = mid, f_mid
            if last == 1:
                f_lo *= 0.5
            last = 1
        else:
            lo, f_lo = mid, f_mid
            if last == -1:
                f_hi *= 0.5
            last = -1
    return hi
