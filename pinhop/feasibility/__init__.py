"""Feasibility (section 3.4, last paragraph): which hops this robot can really do.

* :mod:`~pinhop.feasibility.constraints` -- the constraints, their limits and normalised margins;
* :mod:`~pinhop.feasibility.evaluation` -- one candidate hop planned and checked by inverse
  dynamics (:func:`evaluate`, :class:`Evaluator` for batches);
* :mod:`~pinhop.feasibility.guard` -- the planner's refusal of infeasible hops;
* :mod:`~pinhop.feasibility.sweep` -- grids and seeded samples, chunked, resumable, on a local
  process pool or a Dask cluster (:func:`run_sweep`);
* :mod:`~pinhop.feasibility.table` -- the Parquet table and its schema;
* :mod:`~pinhop.feasibility.query` -- the controller's lookups (:class:`ShapeSelector`).
"""

from pinhop.feasibility.constraints import CONSTRAINTS, FeasibilityLimits
from pinhop.feasibility.evaluation import Binding, Candidate, Evaluation, Evaluator, evaluate
from pinhop.feasibility.guard import ConstraintViolationError, check_hop, require_feasible
from pinhop.feasibility.query import (
    FeasibilityQuery,
    NoFeasibleHopError,
    ShapeChoice,
    ShapeSelector,
)
from pinhop.feasibility.sweep import Axis, SweepInterrupted, SweepSpec, run_sweep
from pinhop.feasibility.table import FeasibilityTable, read_table

__all__ = [
    "CONSTRAINTS",
    "Axis",
    "Binding",
    "Candidate",
    "ConstraintViolationError",
    "check_hop",
    "Evaluation",
    "Evaluator",
    "FeasibilityLimits",
    "FeasibilityQuery",
    "FeasibilityTable",
    "NoFeasibleHopError",
    "ShapeChoice",
    "ShapeSelector",
    "SweepInterrupted",
    "SweepSpec",
    "evaluate",
    "read_table",
    "require_feasible",
    "run_sweep",
]
