"""The speeds of the chosen footholds' hops: a Viterbi pass, every hop checked exactly.

Part of :mod:`pinhop.experiments.footholds` (step 2 of its module docstring).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from pinhop.experiments.footholds_candidates import _feasible_speeds, speed_band
from pinhop.experiments.footholds_settings import CourseInfeasibleError, ScheduleSettings
from pinhop.feasibility.evaluation import Evaluation, evaluator_for
from pinhop.model.robot import Robot
from pinhop.planning.flight import FootMotion, HopObjective
from pinhop.planning.sequence import HopSpec
from pinhop.sim.surfaces import SurfaceTerrain

_EXACT: dict[tuple, Evaluation] = {}
#: Pairs of speeds tried for one hop after its previous before its footholds are changed.
MAX_PAIRS = 400


def _choose_speeds(
    options: list[list[float]],
    nominal: float,
    max_change: float,
    forbidden: set[tuple[int, float, float]] | None = None,
) -> list[float] | None:
    """Viterbi: nu_k in options[k], |nu_k - nu_{k-1}| <= max_change, close to nominal.

    ``forbidden`` holds (k, nu_{k-1}, nu_k) transitions found infeasible.
    """
    forbidden = forbidden or set()
    if any(not o for o in options):
        return None
    costs = [{nu: (nu - nominal) ** 2 for nu in options[0]}]
    backs: list[dict[float, float]] = [{}]
    for k in range(1, len(options)):
        here, back = {}, {}
        for nu in options[k]:
            best, arg = math.inf, None
            for prev, c in costs[-1].items():
                if abs(nu - prev) <= max_change + 1e-9 and (k, prev, nu) not in forbidden:
                    total = c + (nu - nominal) ** 2 + 0.5 * (nu - prev) ** 2
                    if total < best:
                        best, arg = total, prev
            if arg is not None:
                here[nu], back[nu] = best, arg
        if not here:
            return None
        costs.append(here)
        backs.append(back)
    nu = min(costs[-1], key=costs[-1].get)  # type: ignore[arg-type]
    out = [nu]
    for k in range(len(options) - 1, 0, -1):
        nu = backs[k][nu]
        out.append(nu)
    return out[::-1]


def _exact(evaluator: Any, spec: HopSpec, previous: HopSpec | None) -> Evaluation:
    """The exact evaluation of ``spec`` after ``previous`` (cached)."""
    key = (spec, None if previous is None else previous.objective)
    e = _EXACT.get(key)
    if e is None:
        if len(_EXACT) > 50000:
            _EXACT.clear()
        e = _EXACT[key] = evaluator.evaluate(spec, previous)
    return e


def _first_jump(options: list[list[float]], max_change: float) -> int:
    """The first hop whose speeds cannot follow the previous hop's (0 if none)."""
    for k in range(1, len(options)):
        if min(abs(a - b) for a in options[k] for b in options[k - 1]) > max_change + 1e-9:
            return k
    return 0


def landing_motion(slope: float, settings: ScheduleSettings) -> FootMotion | None:
    """The foot's touch-down motion for a landing on ground of ``slope`` (None: the paper's).

    The paper's foot arrives moving back (Xdot_F = -1 m/s) at the top of its path
    (Ydot_F = 0): on ground rising ahead of the foothold it would meet the ground early,
    ahead of it. Landing on such a slope, the foot also descends, Ydot_F = -(s |Xdot_F| +
    ``slope_approach``), so it comes down onto the slope from above.
    """
    if slope <= 0.0:
        return None
    paper = FootMotion()
    return FootMotion(paper.xdot, -(slope * abs(paper.xdot) + settings.slope_approach),
                      paper.xddot, paper.yddot)

@dataclass(frozen=True)
class _Hops:
    """The hops of a path: step lengths and heights and touch-down motions, speeds open."""

    steps: list[tuple[float, float]]
    motions: list[FootMotion | None]
    settings: ScheduleSettings

    def spec(self, k: int, nu: float) -> HopSpec:
        """Hop ``k`` at speed ``nu``."""
        lam, delta = self.steps[k]
        return HopSpec(HopObjective(nu, lam, delta), self.settings.takeoff,
                       self.settings.touchdown, self.motions[k])


def _speed_options(
    robot: Robot, steps: list[tuple[float, float]], velocity: float, settings: ScheduleSettings
) -> list[list[float]]:
    """The feasible speeds of each hop in steady state.

    Raises:
        CourseInfeasibleError: A hop is feasible at no speed.
    """
    options = []
    for k, (lam, delta) in enumerate(steps):
        band = speed_band(robot, lam, delta, settings)
        speeds = _feasible_speeds(band, settings)
        if not speeds:
            nominal = min(band, key=lambda nu: abs(nu - velocity))
            e = band[nominal]
            raise CourseInfeasibleError(
                f"hop {k} (lambda = {lam:.3f} m, delta = {delta:+.3f} m) is feasible at no speed "
                f"from {min(band):.2f} to {max(band):.2f} m/s; at {nominal:.2f} m/s: {e.line()}",
                k, e.binding.constraint,
            )
        options.append(speeds)
    return options


def _no_speeds(
    options: list[list[float]], last_bad: tuple[int, Evaluation] | None,
    settings: ScheduleSettings,
) -> CourseInfeasibleError:
    """The error when the Viterbi pass finds no speeds (after ``last_bad`` was struck out)."""
    if last_bad is not None:
        k, e = last_bad
        return CourseInfeasibleError(
            f"hop {k} is feasible in steady state but at no speed after hop {k - 1} "
            f"(the stance between them; speed changes up to "
            f"{settings.max_velocity_change:.2f} m/s per hop tried): {e.line()}",
            k, e.binding.constraint,
        )
    return CourseInfeasibleError(
        f"no speeds nu_k within {settings.max_velocity_change:.2f} m/s of each other make "
        "every hop feasible (feasible speeds per hop: "
        + "; ".join(f"hop {k}: {min(o):.2f}-{max(o):.2f}" for k, o in enumerate(options))
        + ")", _first_jump(options, settings.max_velocity_change), "velocity_change",
    )


def _check_exactly(
    evaluator: Any, hops: _Hops, speeds: list[float]
) -> tuple[list[Evaluation], tuple[int, Evaluation] | None]:
    """Every hop at ``speeds`` checked exactly after its previous one.

    Returns:
        (the evaluations of the hops up to the first refused one, (its index, the refusing
        evaluation) or None when every hop passes).
    """
    robustness = hops.settings.robustness
    evaluations = []
    for k in range(len(hops.steps)):
        previous = hops.spec(k - 1, speeds[k - 1]) if k > 0 else None
        e = _exact(evaluator, hops.spec(k, speeds[k]), previous)
        if e.feasible:
            # the hop is re-aimed in flight from where the foot really landed: it must
            # stay feasible a few millimetres either side (ScheduleSettings.robustness)
            for d_lam in (-robustness, robustness):
                o = hops.spec(k, speeds[k])
                moved = dataclasses.replace(o, objective=dataclasses.replace(
                    o.objective, step_length=o.objective.step_length + d_lam))
                near = _exact(evaluator, moved, previous)
                if not near.feasible:
                    e = near
                    break
        if not e.feasible:
            return evaluations, (k, e)
        evaluations.append(_exact(evaluator, hops.spec(k, speeds[k]), previous))
    return evaluations, None


def _strike(
    options: list[list[float]],
    forbidden: set[tuple[int, float, float]],
    speeds: list[float],
    bad: tuple[int, Evaluation],
) -> None:
    """Strike out the speed (hop 0) or pair of speeds the exact check refused.

    Raises:
        CourseInfeasibleError: :data:`MAX_PAIRS` pairs refused for one hop.
    """
    k, e = bad
    if k == 0:
        options[0] = [nu for nu in options[0] if nu != speeds[0]]
        return
    forbidden.add((k, speeds[k - 1], speeds[k]))
    if sum(1 for f in forbidden if f[0] == k) > MAX_PAIRS:
        raise CourseInfeasibleError(
            f"hop {k} is feasible in steady state but not after hop {k - 1} at the "
            f"{MAX_PAIRS} pairs of speeds tried: {e.line()}", k, e.binding.constraint,
        )


def _speeds_for(
    robot: Robot,
    terrain: SurfaceTerrain,
    path: list[tuple[float, float, float]],
    velocity: float,
    settings: ScheduleSettings,
) -> tuple[list[HopSpec], list[float], list[Evaluation]]:
    """Speeds for the hops of ``path`` (Viterbi + exact checks).

    Raises:
        CourseInfeasibleError: No sequence of feasible speeds.
    """
    n = len(path) - 1
    steps = [(path[k + 1][0] - path[k][0], path[k + 1][1] - path[k][1]) for k in range(n)]
    motions = [landing_motion(terrain.slope(path[k + 1][0]), settings) for k in range(n)]
    options = _speed_options(robot, steps, velocity, settings)
    hops = _Hops(steps, motions, settings)
    evaluator = evaluator_for(robot)
    forbidden: set[tuple[int, float, float]] = set()
    last_bad: tuple[int, Evaluation] | None = None
    while True:
        speeds = _choose_speeds(options, velocity, settings.max_velocity_change, forbidden)
        if speeds is None:
            raise _no_speeds(options, last_bad, settings)
        evaluations, bad = _check_exactly(evaluator, hops, speeds)
        if bad is None:
            break
        last_bad = bad
        _strike(options, forbidden, speeds, bad)
    return [hops.spec(k, speeds[k]) for k in range(n)], speeds, evaluations
