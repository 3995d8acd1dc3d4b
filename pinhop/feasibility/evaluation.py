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

The steps live in their own modules: :mod:`.candidate` (the inputs), :mod:`.result` (the
outputs), :mod:`.grids` (the time grid), :mod:`.mechanics` (Newton-Euler), :mod:`.flight`
(step 2), :mod:`.impact` (3), :mod:`.stance` (4), :mod:`.margins` and :mod:`.figures` (5),
and :mod:`.evaluator` (the pipeline); this module is their public face.

Hop time runs from -T_st (the previous touch-down) through 0 (take-off) to T_fl (this
touch-down). Planning failures are results (status ``planning_failed`` with the planner's
message), never exceptions.
"""

from __future__ import annotations

# the former single module's private names are re-exported too (noqa: F401), for code that
# reached into it
from pinhop.feasibility.candidate import INPUT_COLUMNS, Candidate, candidate_columns
from pinhop.feasibility.evaluator import _EVALUATORS, Evaluator, evaluate, evaluator_for  # noqa: F401
from pinhop.feasibility.flight import _Flights  # noqa: F401
from pinhop.feasibility.grids import SAMPLES
from pinhop.feasibility.grids import cumulative_integration as _cumulative_integration  # noqa: F401
from pinhop.feasibility.grids import lobatto as _lobatto  # noqa: F401
from pinhop.feasibility.grids import quintic_bases as _quintic_bases  # noqa: F401
from pinhop.feasibility.grids import quintic_coefficients as _quintic_coefficients  # noqa: F401
from pinhop.feasibility.margins import _K  # noqa: F401
from pinhop.feasibility.mechanics import _cross  # noqa: F401
from pinhop.feasibility.result import (
    _MARGINS,  # noqa: F401
    FIGURE_COLUMNS,
    STATUS_FAILED,
    STATUS_FEASIBLE,
    STATUS_INFEASIBLE,
    Binding,
    Evaluation,
)
from pinhop.feasibility.result import failed_evaluation as _failed_evaluation  # noqa: F401

__all__ = [
    "Binding",
    "Candidate",
    "Evaluation",
    "Evaluator",
    "FIGURE_COLUMNS",
    "INPUT_COLUMNS",
    "SAMPLES",
    "STATUS_FAILED",
    "STATUS_FEASIBLE",
    "STATUS_INFEASIBLE",
    "candidate_columns",
    "evaluate",
    "evaluator_for",
]

