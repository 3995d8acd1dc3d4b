"""Feasibility (section 3.4, last paragraph): which hops this robot can really do.

* :mod:`~pinhop.feasibility.constraints` -- the constraints, their limits and normalised margins;
* :mod:`~pinhop.feasibility.evaluation` -- one candidate hop planned and checked by inverse
  dynamics (:func:`evaluate`, :class:`Evaluator` for batches); its parts:
  :mod:`~pinhop.feasibility.candidate` (the inputs), :mod:`~pinhop.feasibility.result` (the
  outputs), :mod:`~pinhop.feasibility.grids` (the time grid),
  :mod:`~pinhop.feasibility.mechanics` (planar Newton-Euler), :mod:`~pinhop.feasibility.flight`
  (the batched flights), :mod:`~pinhop.feasibility.impact` (the touch-down),
  :mod:`~pinhop.feasibility.stance` (the stance's inverse dynamics),
  :mod:`~pinhop.feasibility.margins` and :mod:`~pinhop.feasibility.figures` (the margins and
  key figures), :mod:`~pinhop.feasibility.evaluator` (the pipeline);
* :mod:`~pinhop.feasibility.guard` -- the planner's refusal of infeasible hops;
* :mod:`~pinhop.feasibility.sweep` -- grids and seeded samples, chunked, resumable, on a local
  process pool or a Dask cluster (:func:`run_sweep`); its parts:
  :mod:`~pinhop.feasibility.sweep_spec` (the TOML spec), :mod:`~pinhop.feasibility.chunks`
  (the chunk store), :mod:`~pinhop.feasibility.executors` (where the chunks run);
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
