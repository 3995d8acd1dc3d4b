"""The controller's reference tables: a flight or stance plan tabulated on a uniform grid.

Each phase's references (angles, rates and feed-forward torques) are tabulated once, so a
control step costs an interpolation only (:class:`~pinhop.control.schedule.ReferenceTable`).
Two implementations of each table:

* the compiled kernels (``pinhop/native/src/tables.cpp``), one call per table, used when the
  kernels library is built;
* the Python reference (:func:`flight_table_python`, :func:`stance_table_python`): the
  plan's vectorised samplers and the batched inverse dynamics
  (:func:`~pinhop.model.analytic.chain_inverse_dynamics`), the fallback and what the tests
  compare the compiled tables with (1e-12 relative: the kernels do the same arithmetic
  except the quintics' and the quadrature's sums, which numpy does in matrix products).
"""

from __future__ import annotations

import math

import numpy as np

from pinhop.control.schedule import ReferenceTable
from pinhop.errors import ConfigurationError
from pinhop.model.analytic import chain_inverse_dynamics
from pinhop.model.robot import RobotParameters
from pinhop.native import tables as native
from pinhop.planning.flight import FlightPlan
from pinhop.planning.flight.compiled import flight_vector, robot_pair
from pinhop.planning.flight.compiled import foot_heights as compiled_heights
from pinhop.planning.stance import StancePlan

#: The landing dip is measured over the flight's last quarter.
DIP_FROM = 0.75


def reference_grid(duration: float, step: float) -> tuple[np.ndarray, float]:
    """The table's grid: ``n = max(ceil(duration / step), 2) + 1`` points from 0 to duration."""
    n = max(int(math.ceil(duration / step)), 2) + 1
    return np.linspace(0.0, duration, n), duration / (n - 1)


def grid_minimum(values: np.ndarray, where: np.ndarray) -> float:
    """The minimum of a smooth function sampled on a uniform grid, among the ``where`` points.

    The vertex of the parabola through the lowest point and its two neighbours.
    """
    masked = np.where(where, values, np.inf)
    i = int(np.argmin(masked))
    if i == 0 or i == values.size - 1 or not (where[i - 1] and where[i + 1]):
        return float(values[i])
    lo, mid, hi = float(values[i - 1]), float(values[i]), float(values[i + 1])
    curvature = lo - 2.0 * mid + hi
    if curvature <= 0.0:
        return mid
    return mid - (hi - lo) ** 2 / (8.0 * curvature)


def landing_heights(plan: FlightPlan, points: int = 64) -> np.ndarray:
    """The plan's foot heights on ``points`` times over its last quarter [m].

    By the compiled kernel when it is built, else by :meth:`FlightPlan.sample_grid` (the
    reference; the two agree to round-off).
    """
    start = DIP_FROM * plan.T_fl
    heights = compiled_heights(plan, start, points)
    if heights is None:
        times = np.linspace(start, plan.T_fl, points)
        heights = plan.sample_grid(times, orders=(), foot=(0,)).foot[0][1]
    return heights


def _landing_dip(plan: FlightPlan, minimum: float) -> float:
    """How far the foot's lowest point over the last quarter lies below its landing height."""
    return max(0.0, plan.takeoff_foot[1] + plan.objective.step_height - minimum)


# -- the Python reference ------------------------------------------------------------------


def flight_table_python(
    params: RobotParameters, plan: FlightPlan, step: float, feedforward: bool
) -> tuple[ReferenceTable, float]:
    """The flight's reference table, and the plan's landing dip measured on its grid.

    Args:
        params: Parameters of the inverse dynamics (the plan samples with its own).
        plan: The flight plan.
        step: Largest grid step [s].
        feedforward: Tabulate the knee and hip torques (else zero).
    """
    times, step = reference_grid(plan.T_fl, step)
    sampled = plan.sample_grid(times, foot=(2, 0))
    (z12, z23, th3), (d12, d23, d3), (a12, a23, a3) = sampled.angles
    q_ref = np.stack([th3 - z23 - z12, z12, z23], axis=1)
    v_ref = np.stack([d3 - d23 - d12, d12, d23], axis=1)
    tau = np.zeros_like(q_ref)
    if feedforward:
        # The computed torque of the flying robot at every grid point, batched: the plan
        # keeps the COG ballistic and mu_G constant, so with the plan's own foot
        # acceleration the base rows of the inverse dynamics vanish and the knee and hip
        # rows are the floating-base torques (tests compare with
        # floating_base_inverse_dynamics).
        _, tau[:, 1], tau[:, 2] = chain_inverse_dynamics(
            params, (z12, z23, th3), (d12, d23, d3), (a12, a23, a3), sampled.foot[0],
        )
    heights = sampled.foot[1][1]
    minimum = grid_minimum(heights, times >= DIP_FROM * plan.T_fl)
    return ReferenceTable(plan.T_fl, step, q_ref, v_ref, tau), _landing_dip(plan, minimum)


def stance_table_python(
    params: RobotParameters, plan: StancePlan, step: float, feedforward: bool
) -> ReferenceTable:
    """The stance's reference table (the foot-fixed inverse dynamics' torques if asked)."""
    times, step = reference_grid(plan.duration, step)
    (t12, t23, t1), (d12, d23, d1), (a12, a23, a1) = plan.sample(times)
    q_ref = np.stack([t1, t12, t23], axis=1)
    v_ref = np.stack([d1, d12, d23], axis=1)
    tau = np.zeros_like(q_ref)
    if feedforward:
        # The foot stands still: the stance inverse dynamics' actuated rows, batched
        # (those of stance_inverse_dynamics without its checks; a test compares them).
        tau[:, 0], tau[:, 1], tau[:, 2] = chain_inverse_dynamics(
            params,
            (t12, t23, t1 + t12 + t23), (d12, d23, d1 + d12 + d23),
            (a12, a23, a1 + a12 + a23),
        )
    return ReferenceTable(plan.duration, step, q_ref, v_ref, tau)


# -- the compiled tables -------------------------------------------------------------------


def stance_vector(plan: StancePlan) -> tuple[float, ...]:
    """The stance's three quintics in the kernels' layout (their duration, coefficients)."""
    polys = (plan.theta12, plan.theta23, plan.theta1)
    duration = polys[0].duration
    if any(p.duration != duration for p in polys):
        raise ConfigurationError("a stance plan's quintics must share a duration")
    return (duration, *polys[0].coefficients, *polys[1].coefficients, *polys[2].coefficients)


def flight_table(
    params: RobotParameters, plan: FlightPlan, step: float, feedforward: bool
) -> tuple[ReferenceTable, float]:
    """:func:`flight_table_python`, by the compiled kernel when it is built (one call)."""
    if not native.available():
        return flight_table_python(params, plan, step, feedforward)
    n = max(int(math.ceil(plan.T_fl / step)), 2) + 1
    out = native.flight_rows(
        robot_pair(plan.params, params), flight_vector(plan), n, feedforward,
        DIP_FROM * plan.T_fl,
    )
    assert out is not None
    rows, minimum = out
    table = ReferenceTable.of_rows(plan.T_fl, plan.T_fl / (n - 1), rows)
    return table, _landing_dip(plan, minimum)


def stance_table(
    params: RobotParameters, plan: StancePlan, step: float, feedforward: bool
) -> ReferenceTable:
    """:func:`stance_table_python`, by the compiled kernel when it is built (one call)."""
    if not native.available():
        return stance_table_python(params, plan, step, feedforward)
    n = max(int(math.ceil(plan.duration / step)), 2) + 1
    rows = native.stance_rows(robot_pair(params, params), stance_vector(plan), plan.duration,
                              n, feedforward)
    assert rows is not None
    return ReferenceTable.of_rows(plan.duration, plan.duration / (n - 1), rows)
