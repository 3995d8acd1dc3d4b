"""The :class:`Evaluator`: a batch of candidates planned, then checked as arrays.

It holds one robot's model data and the time grid, and runs the pipeline of
:mod:`pinhop.feasibility.evaluation`: plan the flights (:mod:`.flight`), evaluate them on the
grid, predict the impacts (:mod:`.impact`), plan the stances between them and their inverse
dynamics (:mod:`.stance`), assemble the margins (:mod:`.margins`) and key figures
(:mod:`.figures`).
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from pinhop.errors import ConfigurationError, PinhopError
from pinhop.feasibility.candidate import INPUT_COLUMNS, Candidate, candidate_columns
from pinhop.feasibility.constraints import FeasibilityLimits
from pinhop.feasibility.figures import fill_figures
from pinhop.feasibility.flight import Flights, batched_flights, plan_row, plan_rows
from pinhop.feasibility.grids import SAMPLES, cumulative_integration, lobatto, quintic_bases
from pinhop.feasibility.impact import predict_impacts
from pinhop.feasibility.margins import (
    _K,
    choose_binding,
    hop_slacks,
    hop_times,
    reduce_slacks,
)
from pinhop.feasibility.mechanics import LegBody, link_motion, newton_euler
from pinhop.feasibility.result import Evaluation, Outcome, failed_evaluation
from pinhop.feasibility.stance import plan_stances
from pinhop.model import analytic
from pinhop.model.robot import Robot, load_robot
from pinhop.planning.flight import Clearance, FlightSettings, KickFactors, plan_flight
from pinhop.planning.sequence import HopSpec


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
        self._s = lobatto(samples)
        self._integrate = cumulative_integration(samples)
        self._bases = quintic_bases(self._s)
        self.body = LegBody.from_params(p)
        b = self.body
        self._lengths, self._L, self._m, self._I, self._M, self._g = (
            b.lengths, b.L, b.m, b.inertia, b.M, b.g
        )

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
                return failed_evaluation("planning", "flight", str(exc))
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

    def _flight_time(self, x: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Eq. (12): the touch-down COG must be ahead of the take-off COG.

        Returns:
            The flight time margin and X_G^td - X_G^to [m].
        """
        p = self.params
        xg_to = np.asarray(analytic.cog_offset(
            p, x["takeoff_theta12"], x["takeoff_theta23"], x["takeoff_theta3"]
        )[0])
        xg_td = x["step_length"] + np.asarray(analytic.cog_offset(
            p, x["touchdown_theta12"], x["touchdown_theta23"], x["touchdown_theta3"]
        )[0])
        scale = np.maximum(np.abs(x["step_length"]), 1e-3)
        return (xg_td - xg_to) / scale, xg_td - xg_to

    def _evaluate(self, x: dict[str, np.ndarray], n: int) -> dict[str, np.ndarray]:
        out = Outcome.empty(n)
        steady = np.isnan(x["previous_velocity"])
        prev = {
            k: np.where(steady, x[k], x[f"previous_{k}"])
            for k in ("velocity", "step_length", "step_height")
        }
        out.margins[_K["flight_time"]], gap = self._flight_time(x)
        plans, own, before = plan_rows(
            self, x, steady, prev, out, out.margins[_K["flight_time"]], gap
        )
        ok = np.flatnonzero(own >= 0)
        if ok.size:
            self._check(x, ok, plans, own[ok], before[ok], prev, out.margins, out.figures)
            choose_binding(
                out, ok, self._binding_times, self._first_violation, self._first_phase
            )
        return out.columns(own, ok)

    def _check(self, x, ok, plans, own, before, prev, margins, figures) -> None:  # noqa: ANN001
        """Check the planned rows ``ok``: their margins (in place) and key figures."""
        fl = batched_flights(self, plans)
        imp = predict_impacts(self.robot.model, self._data, fl)
        nu, lam = x["velocity"][ok], x["step_length"][ok]
        st = plan_stances(self.body, self._s, self._bases, fl, imp, own, before,
                          (nu, lam, prev["velocity"][ok]))
        slack = hop_slacks(self, fl, imp, st, own, (nu, lam, x["step_height"][ok]))
        times = hop_times(self._s, st, fl.T[own])
        value, self._binding_times, first, first_phase = reduce_slacks(slack, times)
        self._first_violation, self._first_phase = first, first_phase
        # the flight time margin comes from eq. (12), not from the samples
        k_ft = _K["flight_time"]
        flight_time = margins[k_ft, ok]
        margins[:, ok] = value
        margins[k_ft, ok] = flight_time
        self._binding_times[0][k_ft] = 0.0
        self._binding_times[1][k_ft] = 1
        self._first_violation[k_ft] = 0.0
        self._first_phase[k_ft] = 1
        fill_figures(figures, ok, plans, own, fl, imp, st)
        # for the tests and the guard: the last batch's arrays
        self.last = {
            "flights": fl, "impacts": imp, "own": own, "before": before,
            "stance_coef": st.coef, "stance_torques": st.torques,
            "stance_reaction": st.reaction, "T_st": st.T_st, "times": times,
        }

    # -- the steps, as methods (kept for callers of the former single module) ------------

    def _plan(self, x: dict[str, np.ndarray], i: int, nu: float, lam: float, delta: float) -> Any:
        return plan_row(self, x, i, nu, lam, delta)

    def _flights(self, plans: list[Any]) -> Flights:
        return batched_flights(self, plans)

    def _impacts(self, fl: Flights) -> dict[str, np.ndarray]:
        return predict_impacts(self.robot.model, self._data, fl)

    def _links(self, ang: np.ndarray, rate: np.ndarray, acc: np.ndarray) -> tuple:
        return link_motion(self.body, ang, rate, acc)

    def _torques(self, ang, acc, rel, rel_a, a_foot):  # noqa: ANN001, ANN202
        tau, self._last_reaction = newton_euler(self.body, ang, acc, rel, rel_a, a_foot)
        return tau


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
    """Evaluate one candidate hop (see :mod:`pinhop.feasibility.evaluation`).

    Args:
        candidate: The candidate, or a :class:`HopSpec`.
        robot: The robot (default :func:`load_robot`, cached).
        limits: The limits (default the robot's).
        previous: With a HopSpec: the previous hop (None: steady state).

    Returns:
        The evaluation; a planning failure is a result, not an exception.
    """
    return evaluator_for(robot, limits).evaluate(candidate, previous)


__all__ = ["Evaluator", "evaluate", "evaluator_for"]
