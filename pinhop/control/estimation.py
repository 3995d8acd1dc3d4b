"""Estimating the body's mass from the flights the robot actually flew.

The controller plans with a model; a real robot's body mass is rarely known to 20 % (a
battery, a payload). A flight shows it: between the take-off and the touch-down only gravity
acts, so with every link's COM position ``c_i(q)`` and velocity ``v_i(q, v)`` from the
measured states (forward kinematics of the model, which is right about the geometry),

* the linear momentum changes by the weight's impulse: ``sum_i m_i (v_i(1) - v_i(0) - g T) = 0``,
* the COG follows the parabola: ``sum_i m_i (c_i(1) - c_i(0) - v_i(0) T - g T^2 / 2) = 0``.

Both are linear in the masses and only their ratios are observable (a robot uniformly
heavier flies the same), so with the legs' masses taken as known the four equations (x and
y of each) give the body mass ``m_3`` by least squares, ``a + m_3 b = 0``. The estimator
accumulates ``sum a.b`` and ``sum b.b`` over the flights (recursive least squares with equal
weights), so noise averages out hop after hop; the second equation is divided by T to give
both the unit of a momentum. A flight that was not ballistic (pushed) fits its four
equations badly: beyond ``MAX_RESIDUAL`` it is left out, so a push does not teach the
controller a wrong model.

:class:`BodyMassEstimator` does the arithmetic; :func:`with_body_mass` builds the robot the
controller then plans with (model and paper parameters both changed, the rotational inertia
scaled with the mass). ``ControllerSettings.estimate_body_mass`` switches it on.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin

from pinhop.model.robot import Robot

#: Joint indices of the links (lower leg, upper leg, body).
_LINKS = (1, 2, 3)
#: The estimate stays within this factor of the nominal body mass (a guard against a
#: corrupted flight, e.g. one cut short by a push; issue 13 asks for +-20 %).
MAX_MASS_FACTOR = 2.0
#: Flights shorter than this are not used [s] (a bounce is not a flight).
MIN_FLIGHT_TIME = 0.05
#: A flight whose four equations leave a residual beyond this [kg m/s] after its own fit
#: was not ballistic (a push, a bad sample) and is not used: 0.05 kg m/s is 0.4 % of the
#: robot's forward momentum; an unpushed flight leaves ~1e-14, a 1 N s push in mid-flight
#: 0.53, a 0.1 N s push 0.049 (measured).
MAX_RESIDUAL = 0.05


def link_com_states(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """World COM position and velocity (x, y) of each link, shape (3, 2) each."""
    pin.forwardKinematics(model, data, q, v)
    positions = np.empty((3, 2))
    velocities = np.empty((3, 2))
    for row, joint in enumerate(_LINKS):
        placement = data.oMi[joint]
        lever = model.inertias[joint].lever
        twist = data.v[joint]  # local frame
        local = twist.linear + np.cross(twist.angular, lever)
        positions[row] = placement.act(lever)[:2]
        velocities[row] = (placement.rotation @ local)[:2]
    return positions, velocities


class BodyMassEstimator:
    """Least-squares estimate of the body mass from flights (see the module doc).

    Args:
        robot: The nominal robot (its leg masses are taken as known).
    """

    def __init__(self, robot: Robot) -> None:
        self.nominal = robot
        self._model = robot.model
        self._data = robot.model.createData()
        self._gravity = np.asarray(robot.model.gravity.linear[:2], dtype=float)
        self._ab = 0.0
        self._bb = 0.0
        self._aa = 0.0
        self.flights = 0
        self.rejected = 0
        self.last_residual = math.nan

    def add_flight(self, t0: float, q0: np.ndarray, v0: np.ndarray, t1: float,
                   q1: np.ndarray, v1: np.ndarray) -> bool:
        """Use the flight from ``(q0, v0)`` at ``t0`` to ``(q1, v1)`` at ``t1`` (True: used)."""
        duration = float(t1 - t0)
        if not (math.isfinite(duration) and duration >= MIN_FLIGHT_TIME):
            return False
        c0, w0 = link_com_states(self._model, self._data, q0, v0)
        c1, w1 = link_com_states(self._model, self._data, q1, v1)
        g = self._gravity
        momentum = w1 - w0 - g * duration  # (3, 2), per unit mass of each link
        parabola = (c1 - c0 - w0 * duration - 0.5 * g * duration**2) / duration
        rows = np.concatenate([momentum, parabola], axis=1)  # (3, 4)
        masses = np.array([self._model.inertias[j].mass for j in _LINKS])
        a = masses[0] * rows[0] + masses[1] * rows[1]
        b = rows[2]
        if not (np.isfinite(a).all() and np.isfinite(b).all()) or not b @ b > 0.0:
            return False
        own = -float(a @ b) / float(b @ b)
        self.last_residual = float(np.linalg.norm(a + own * b))
        if self.last_residual > MAX_RESIDUAL:
            self.rejected += 1
            return False
        self._ab += float(a @ b)
        self._bb += float(b @ b)
        self._aa += float(a @ a)
        self.flights += 1
        return True

    @property
    def standard_error(self) -> float:
        """Standard error of the estimate [kg] from the residuals (nan before a flight)."""
        if self._bb <= 0.0:
            return math.nan
        rss = max(self._aa - self._ab**2 / self._bb, 0.0)
        return math.sqrt(rss / max(4 * self.flights - 1, 1) / self._bb)

    @property
    def least_squares(self) -> float | None:
        """The least-squares body mass of the flights used [kg] (None before one)."""
        return -self._ab / self._bb if self._bb > 0.0 else None

    @property
    def body_mass(self) -> float | None:
        """The body mass to plan with [kg], or None to keep the nominal model.

        None before a usable flight, when the estimate is implausible, or when it is within
        3 standard errors of the nominal mass (noise, not a mismatch).
        """
        estimate = self.least_squares
        if estimate is None:
            return None
        nominal = float(self._model.inertias[3].mass)
        if not (nominal / MAX_MASS_FACTOR <= estimate <= nominal * MAX_MASS_FACTOR):
            return None
        if abs(estimate - nominal) <= 3.0 * self.standard_error + 1e-9 * nominal:  # round-off
            return None
        return estimate


def with_body_mass(robot: Robot, mass: float) -> Robot:
    """``robot`` with the body's mass ``mass`` [kg] in its model and its paper parameters."""
    model = pin.Model(robot.model)
    inertia = model.inertias[3]
    ratio = mass / float(inertia.mass)
    model.inertias[3] = pin.Inertia(mass, np.array(inertia.lever),
                                    np.array(inertia.inertia) * ratio)
    params = robot.params
    body = dataclasses.replace(params.body, mass=mass, inertia=params.body.inertia * ratio)
    return dataclasses.replace(robot, model=model,
                               loaded_params=dataclasses.replace(params, body=body))
