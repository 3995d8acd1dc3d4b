"""Footholds chosen for the user: from a terrain and a goal to a sequence of feasible hops.

:func:`schedule_hops` takes a :class:`~pinhop.sim.surfaces.SurfaceTerrain`, a start, a goal
("cross to x = ...") and a nominal speed, and returns a :class:`HopSchedule`:

1. **Footholds.** Every surface offers footholds where the whole foot (heel ``l_F2``
   behind the ankle, toe ``l_F1`` ahead) stands on it with at least ``edge_margin`` to its
   ends, on a 1 cm grid (a stone's centre, where its margin is largest, always among them).
   A shortest path over (foothold, speed) states (a hop costs 1, plus its distance from the
   nominal step length, plus the lack of margin to the stone's edges, capped at
   ``margin_cap``, plus its speed's distance from the nominal) picks the footholds from the
   start to the first foothold at or beyond the goal. A hop is an edge only if its step
   length is within ``step_range``, its height within ``max_step_height``, nothing between
   its footholds stands higher than both, its speed is one of ``velocities`` that makes it
   feasible in steady state (the feasibility evaluation of :mod:`pinhop.feasibility`,
   batched, cached per 5 mm of lambda and delta) and differs from the previous hop's by at
   most ``max_velocity_change``. So long flat parts get as many hops as they need (a step
   split), and a stone too far for one hop is refused.
2. **Speeds, checked exactly.** Along that path each hop's nu is chosen again from its
   feasible speeds (a Viterbi pass, as close to the nominal as the bounded change allows),
   and every hop is checked exactly with the previous hop's objectives (the stance between
   them) and with its step length ``robustness`` shorter and longer (the controller re-aims
   each hop from where the foot really landed). A pair of speeds refused there is struck
   out; when a hop fails at every pair, the path is searched again without that hop's
   footholds (another place on the stone, another stone). Where no schedule keeps the
   ``robustness`` margin, it is chosen without it, and the notes say so.
3. Where the request cannot be met it **adapts and says so** (``HopSchedule.notes``: a
   speed changed from the nominal, more hops than the nominal step length would need,
   footholds moved, the margin dropped), or **refuses** with :class:`CourseInfeasibleError`,
   naming the hop and the constraint.

Explicit footholds (``footholds=``) skip step 1; they are validated (on a surface, the
whole foot on it) and go through step 2.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pinhop.errors import InfeasibleHopError
from pinhop.feasibility.evaluation import (
    Candidate,
    Evaluation,
    candidate_columns,
    evaluator_for,
)
from pinhop.model.coordinates import Shape
from pinhop.model.robot import Robot
from pinhop.planning.flight import PAPER_TAKEOFF, PAPER_TOUCHDOWN, FootMotion, HopObjective
from pinhop.planning.sequence import HopSpec
from pinhop.sim.surfaces import SurfaceTerrain

#: The speeds a hop may take [m/s] (0.1 m/s apart).
DEFAULT_VELOCITIES = tuple(round(0.5 + 0.1 * k, 2) for k in range(11))


class CourseInfeasibleError(InfeasibleHopError):
    """No sequence of feasible hops crosses the course.

    Attributes:
        hop_index: The hop that cannot be made (0: the first flight).
        constraint: The constraint that forbids it ("step_length", "step_height",
            "foothold", "obstacle", or a feasibility constraint name).
    """

    def __init__(self, message: str, hop_index: int, constraint: str) -> None:
        super().__init__(message)
        self.hop_index = hop_index
        self.constraint = constraint


@dataclass(frozen=True)
class ScheduleSettings:
    """How :func:`schedule_hops` chooses.

    Attributes:
        step_length: Nominal step length lambda [m].
        step_range: Admissible step lengths (min, max) [m].
        max_step_height: Largest |delta| [m].
        max_velocity_change: Largest |nu_k - nu_{k-1}| [m/s].
        velocities: Speeds a hop may take [m/s].
        edge_margin: Smallest distance of toe and heel to the ends of their surface [m].
        margin_cap: Margins beyond this count as this [m] (long flat parts are all good).
        grid: Spacing of the candidate footholds on a surface [m].
        band_margin: Smallest normalised feasibility margin a speed needs in steady state.
        robustness: Each chosen hop must also be feasible with its step length this much
            shorter and longer [m] (it is re-aimed from where the foot really landed).
        slope_approach: Extra downward foot speed landing on an upward slope [m/s]
            (:func:`landing_motion`).
        takeoff: Take-off shape of every hop.
        touchdown: Touch-down shape of every hop.
    """

    step_length: float = 0.4
    step_range: tuple[float, float] = (0.28, 0.55)
    max_step_height: float = 0.06
    max_velocity_change: float = 0.3
    velocities: tuple[float, ...] = DEFAULT_VELOCITIES
    edge_margin: float = 0.01
    margin_cap: float = 0.03
    grid: float = 0.01
    band_margin: float = 0.01
    slope_approach: float = 0.05
    robustness: float = 0.005
    takeoff: Shape = PAPER_TAKEOFF
    touchdown: Shape = PAPER_TOUCHDOWN


@dataclass(frozen=True)
class HopSchedule:
    """The chosen hops.

    Attributes:
        footholds: Foothold 0 (the take-off) to K (the last landing), (x, y) [m].
        hops: The K hops (objectives and shapes); hop k flies from foothold k to k + 1.
        margins: Distance of the foot's ends to its surface's edges at each foothold [m].
        evaluations: The exact feasibility evaluation of each hop (with its previous hop).
        notes: What was adapted, in words.
    """

    footholds: tuple[tuple[float, float], ...]
    hops: tuple[HopSpec, ...]
    margins: tuple[float, ...]
    evaluations: tuple[Evaluation, ...] = field(repr=False)
    notes: tuple[str, ...] = ()


#: Rounding of lambda and delta for the cached speed bands [m].
BAND_GRID = 0.005

_BANDS: dict[tuple, dict[float, Evaluation]] = {}
_EXACT: dict[tuple, Evaluation] = {}
#: Pairs of speeds tried for one hop after its previous before its footholds are changed.
MAX_PAIRS = 400


def _evaluate_many(robot: Robot, candidates: list[Candidate]) -> list[Evaluation]:
    evaluator = evaluator_for(robot)
    out = evaluator.evaluate_columns(candidate_columns(candidates, robot.params.gravity))
    n = len(candidates)
    return [Evaluation.from_row({k: v[i] for k, v in out.items()}) for i in range(n)]


def speed_band(
    robot: Robot, step_length: float, step_height: float, settings: ScheduleSettings
) -> dict[float, Evaluation]:
    """Steady-state evaluation of each speed of ``settings.velocities`` for (lambda, delta).

    Both are rounded to :data:`BAND_GRID` (cached): a prefilter, every chosen hop is then
    checked exactly.
    """
    lam = round(step_length / BAND_GRID) * BAND_GRID
    delta = round(step_height / BAND_GRID) * BAND_GRID
    key = (id(robot), lam, delta, settings.velocities, settings.takeoff, settings.touchdown)
    band = _BANDS.get(key)
    if band is None:
        candidates = [
            Candidate(HopObjective(nu, lam, delta), settings.takeoff, settings.touchdown)
            for nu in settings.velocities
        ]
        band = dict(zip(settings.velocities, _evaluate_many(robot, candidates), strict=True))
        if len(_BANDS) > 20000:
            _BANDS.clear()
        _BANDS[key] = band
    return band


def _feasible_speeds(band: dict[float, Evaluation], settings: ScheduleSettings) -> list[float]:
    return [
        nu for nu, e in band.items() if e.feasible and e.binding.margin >= settings.band_margin
    ]


def _foot(robot: Robot) -> tuple[float, float]:
    return robot.params.toe_length, robot.params.heel_length


def foothold_margin(terrain: SurfaceTerrain, x: float, toe: float, heel: float) -> float:
    """Distance of the foot's ends to the edges of the surface under the ankle [m].

    Negative: the foot overhangs; -inf over a gap.
    """
    k = terrain.surface_at(x)
    if k is None:
        return -math.inf
    s = terrain.surfaces[k]
    return min(x - heel - s.x0, s.x1 - toe - x)


def check_footholds(
    terrain: SurfaceTerrain, xs: Sequence[float], robot: Robot, edge_margin: float = 0.0
) -> list[tuple[float, float]]:
    """Validate explicit footholds: each on a surface with the whole foot on it.

    Raises:
        CourseInfeasibleError: A foothold over a gap, or a foot longer than its stone part.
    """
    toe, heel = _foot(robot)
    out = []
    for k, x in enumerate(xs):
        if not (isinstance(x, int | float) and math.isfinite(x)):
            raise CourseInfeasibleError(
                f"foothold {k} must be a finite x [m], got {x!r}", k, "foothold"
            )
        surface = terrain.surface_at(float(x))
        if surface is None:
            raise CourseInfeasibleError(
                f"foothold {k} at x = {x:.3f} m is over a gap (no ground there)", max(k - 1, 0),
                "foothold",
            )
        s = terrain.surfaces[surface]
        if s.length < toe + heel + 2 * edge_margin:
            raise CourseInfeasibleError(
                f"foothold {k}: the foot ({toe + heel:.3f} m, heel {heel} + toe {toe}) is longer "
                f"than surface {s.label} ({s.length:.3f} m) it must stand on",
                max(k - 1, 0), "foothold",
            )
        margin = foothold_margin(terrain, float(x), toe, heel)
        if margin < edge_margin:
            raise CourseInfeasibleError(
                f"foothold {k} at x = {x:.3f} m: the foot overhangs surface {s.label} by "
                f"{-margin:.3f} m (toe and heel must both stand on it)", max(k - 1, 0),
                "foothold",
            )
        out.append((float(x), terrain.height(float(x))))
    return out


def _candidates(
    terrain: SurfaceTerrain, toe: float, heel: float, settings: ScheduleSettings
) -> list[tuple[float, float, int, float]]:
    found = []
    for k, s in enumerate(terrain.surfaces):
        a = s.x0 + heel + settings.edge_margin
        b = s.x1 - toe - settings.edge_margin
        if b < a:
            continue
        n = int(math.floor((b - a) / settings.grid)) + 1
        xs = set(np.linspace(a, b, n).tolist()) if n > 1 else set()
        xs.add(0.5 * (a + b))
        for x in sorted(xs):
            found.append((x, s.height(x), k, foothold_margin(terrain, x, toe, heel)))
    return found


def _highest_between(terrain: SurfaceTerrain, x_a: float, x_b: float) -> float:
    top = -math.inf
    for s in terrain.surfaces:
        lo, hi = max(s.x0, x_a), min(s.x1, x_b)
        if hi > lo:
            top = max(top, s.height(lo), s.height(hi))
    return top


def _edge(
    robot: Robot,
    terrain: SurfaceTerrain,
    velocity: float,
    settings: ScheduleSettings,
    a: tuple[float, float, int, float],
    b: tuple[float, float, int, float],
) -> tuple[float | None, tuple[str, str], list[float]]:
    """The cost of a hop from foothold ``a`` to ``b`` and its feasible speeds.

    A cost of None: not a hop, and why.
    """
    xi, yi, _, _ = a
    xj, yj, _, mj = b
    lam, delta = xj - xi, yj - yi
    if abs(delta) > settings.max_step_height:
        return None, ("step_height", f"the next foothold is {delta:+.3f} m higher (largest "
                      f"{settings.max_step_height:.3f} m)"), []
    if _highest_between(terrain, xi, xj) > max(yi, yj) + 1e-9:
        return None, ("obstacle", f"ground between x = {xi:.3f} and {xj:.3f} m stands higher "
                      "than both footholds"), []
    band = speed_band(robot, lam, delta, settings)
    feasible = _feasible_speeds(band, settings)
    if not feasible:
        nominal = min(band, key=lambda nu: abs(nu - velocity))
        e = band[nominal]
        return None, (e.binding.constraint, f"lambda = {lam:.3f} m, delta = {delta:+.3f} m is "
                      f"feasible at no speed ({e.line()} at nu = {nominal:.2f} m/s)"), []
    cap = settings.margin_cap
    cost = 1.0 + ((lam - settings.step_length) / 0.1) ** 2 + 2.0 * (1.0 - min(mj, cap) / cap)
    return cost, ("", ""), feasible


def _path(
    robot: Robot,
    terrain: SurfaceTerrain,
    start_x: float,
    goal_x: float,
    velocity: float,
    settings: ScheduleSettings,
    banned: set[tuple[float, float]] | None = None,
    memo: dict | None = None,
) -> list[tuple[float, float, float]]:
    toe, heel = _foot(robot)
    start = check_footholds(terrain, [start_x], robot, 0.0)[0]
    nodes = [(start[0], start[1], -1, foothold_margin(terrain, start_x, toe, heel))]
    nodes += [c for c in _candidates(terrain, toe, heel, settings) if c[0] > start_x + 1e-9]
    nodes.sort(key=lambda c: c[0])
    if not any(c[0] >= goal_x - 1e-9 for c in nodes):
        last = terrain.surfaces[-1]
        raise CourseInfeasibleError(
            f"the goal x = {goal_x:.3f} m lies beyond the last foothold the terrain offers "
            f"(its last surface ends at {last.x1:.3f} m)", 0, "foothold",
        )
    xs = np.array([c[0] for c in nodes])
    lo, hi = settings.step_range
    # states (foothold, speed of the hop that landed there): a hop's speed may differ from
    # the previous one's by at most max_velocity_change
    cost: list[dict[float, float]] = [{} for _ in nodes]
    back: list[dict[float, tuple[int, float]]] = [{} for _ in nodes]
    hops = np.zeros(len(nodes), dtype=int)
    cost[0] = {nu: 0.0 for nu in settings.velocities}
    dv = settings.max_velocity_change + 1e-9
    reason: dict[int, tuple[str, str]] = {}  # why the furthest node could not go on
    for i in range(len(nodes)):
        if not cost[i] or xs[i] >= goal_x - 1e-9 and i > 0:
            continue
        xi, yi, _, _ = nodes[i]
        j_lo = int(np.searchsorted(xs, xi + lo - 1e-9))
        j_hi = int(np.searchsorted(xs, xi + hi + 1e-9))
        why = ("step_length", f"no foothold {lo:.2f}-{hi:.2f} m ahead of x = {xi:.3f} m")
        for j in range(j_lo, j_hi):
            xj = nodes[j][0]
            if banned and (round(xi, 6), round(xj, 6)) in banned:
                continue
            edge = memo.get((i, j)) if memo is not None else None
            if edge is None:
                edge = _edge(robot, terrain, velocity, settings, nodes[i], nodes[j])
                if memo is not None:
                    memo[(i, j)] = edge
            step_cost, text, speeds = edge
            if step_cost is None:
                why = text
                continue
            reached = False
            for nu in speeds:
                best, arg = math.inf, None
                for prev, c in cost[i].items():
                    if abs(nu - prev) <= dv and c < best:
                        best, arg = c, prev
                if arg is None:
                    continue
                reached = True
                total = best + step_cost + ((nu - velocity) / 0.2) ** 2
                if total < cost[j].get(nu, math.inf):
                    cost[j][nu] = total
                    back[j][nu] = (i, arg)
                    hops[j] = hops[i] + 1
            if not reached:
                why = ("velocity_change", f"the hop to x = {xj:.3f} m needs a speed more than "
                       f"{settings.max_velocity_change:.2f} m/s from the previous hop's")
        reason[i] = why
    ends = [j for j in range(1, len(nodes)) if xs[j] >= goal_x - 1e-9 and cost[j]]
    if not ends:
        reached_nodes = [i for i in range(len(nodes)) if cost[i]]
        far = max(reached_nodes, key=lambda i: xs[i])
        constraint, text = reason.get(far, ("step_length", "no foothold ahead"))
        raise CourseInfeasibleError(
            f"hop {hops[far]} cannot be made: from the foothold at x = {xs[far]:.3f} m "
            f"({constraint}) {text}", int(hops[far]), constraint,
        )
    end = min(ends, key=lambda j: min(cost[j].values()))
    nu = min(cost[end], key=cost[end].get)  # type: ignore[arg-type]
    chain = [end]
    node = end
    while node != 0:
        node, nu = back[node][nu]
        chain.append(node)
    return [(nodes[i][0], nodes[i][1], nodes[i][3]) for i in reversed(chain)]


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

    def spec(k: int, nu: float) -> HopSpec:
        lam, delta = steps[k]
        return HopSpec(HopObjective(nu, lam, delta), settings.takeoff, settings.touchdown,
                       motions[k])

    evaluator = evaluator_for(robot)
    forbidden: set[tuple[int, float, float]] = set()
    last_bad: tuple[int, Evaluation] | None = None
    while True:
        speeds = _choose_speeds(options, velocity, settings.max_velocity_change, forbidden)
        if speeds is None:
            if last_bad is not None:
                k, e = last_bad
                raise CourseInfeasibleError(
                    f"hop {k} is feasible in steady state but at no speed after hop {k - 1} "
                    f"(the stance between them; speed changes up to "
                    f"{settings.max_velocity_change:.2f} m/s per hop tried): {e.line()}",
                    k, e.binding.constraint,
                )
            raise CourseInfeasibleError(
                f"no speeds nu_k within {settings.max_velocity_change:.2f} m/s of each other make "
                "every hop feasible (feasible speeds per hop: "
                + "; ".join(f"hop {k}: {min(o):.2f}-{max(o):.2f}" for k, o in enumerate(options))
                + ")", _first_jump(options, settings.max_velocity_change), "velocity_change",
            )
        evaluations = []
        bad = None
        for k in range(n):
            previous = spec(k - 1, speeds[k - 1]) if k > 0 else None
            e = _exact(evaluator, spec(k, speeds[k]), previous)
            if e.feasible:
                # the hop is re-aimed in flight from where the foot really landed: it must
                # stay feasible a few millimetres either side (ScheduleSettings.robustness)
                for d_lam in (-settings.robustness, settings.robustness):
                    o = spec(k, speeds[k])
                    moved = dataclasses.replace(o, objective=dataclasses.replace(
                        o.objective, step_length=o.objective.step_length + d_lam))
                    near = _exact(evaluator, moved, previous)
                    if not near.feasible:
                        e = near
                        break
            if not e.feasible:
                bad = (k, e)
                break
            evaluations.append(_exact(evaluator, spec(k, speeds[k]), previous))
        if bad is None:
            break
        k, e = bad
        last_bad = bad
        if k == 0:
            options[0] = [nu for nu in options[0] if nu != speeds[0]]
        else:
            forbidden.add((k, speeds[k - 1], speeds[k]))
            if sum(1 for f in forbidden if f[0] == k) > MAX_PAIRS:
                raise CourseInfeasibleError(
                    f"hop {k} is feasible in steady state but not after hop {k - 1} at the "
                    f"{MAX_PAIRS} pairs of speeds tried: {e.line()}", k, e.binding.constraint,
                )
    return [spec(k, speeds[k]) for k in range(n)], speeds, evaluations


def schedule_hops(
    robot: Robot,
    terrain: SurfaceTerrain,
    goal_x: float,
    velocity: float = 1.0,
    start_x: float | None = None,
    footholds: Sequence[float] | None = None,
    settings: ScheduleSettings | None = None,
) -> HopSchedule:
    """Choose footholds, objectives and shapes so every hop is feasible (module docstring).

    Args:
        robot: The robot.
        terrain: The terrain.
        goal_x: Cross to this abscissa [m] (the last foothold is at or beyond it).
        velocity: Nominal forward speed [m/s].
        start_x: Ankle abscissa at the first take-off [m] (default: on the first surface,
            0.1 m into its admissible part, or its centre when shorter).
        footholds: Explicit foothold abscissae, the start first [m] (then ``start_x`` and
            ``goal_x`` are not used to place them).
        settings: How to choose.

    Returns:
        The schedule.

    Raises:
        CourseInfeasibleError: No sequence of feasible hops crosses; the message names the
            hop and the constraint.
    """
    settings = settings if settings is not None else ScheduleSettings()
    toe, heel = _foot(robot)
    notes: list[str] = []
    if footholds is not None:
        if len(footholds) < 2:
            raise CourseInfeasibleError("explicit footholds need the start and at least one more",
                                        0, "foothold")
        points = check_footholds(terrain, list(footholds), robot, 0.0)
        path = [(x, y, foothold_margin(terrain, x, toe, heel)) for x, y in points]
        for k in range(len(path) - 1):
            lam = path[k + 1][0] - path[k][0]
            if lam <= 0.0:
                raise CourseInfeasibleError(
                    f"hop {k}: foothold {k + 1} (x = {path[k + 1][0]:.3f} m) is not ahead of "
                    f"foothold {k}", k, "step_length",
                )
    else:
        path = None
        if start_x is None:
            first = terrain.surfaces[0]
            a, b = first.x0 + heel + settings.edge_margin, first.x1 - toe - settings.edge_margin
            start_x = 0.5 * (a + b) if b - a < 0.2 else a + 0.1
    try:
        return _schedule(robot, terrain, goal_x, velocity, start_x, footholds, settings,
                         path, list(notes))
    except CourseInfeasibleError:
        if settings.robustness == 0.0:
            raise
    # without the margin either side of each step length: the hops are re-aimed from where
    # the foot lands, so a hop may come closer to its limits (the guard still checks it)
    relaxed = dataclasses.replace(settings, robustness=0.0)
    notes.append(f"no schedule with every step length feasible +-{1e3 * settings.robustness:.0f}"
                 " mm: chosen without that margin")
    return _schedule(robot, terrain, goal_x, velocity, start_x, footholds, relaxed, path, notes)


def _schedule(
    robot: Robot,
    terrain: SurfaceTerrain,
    goal_x: float,
    velocity: float,
    start_x: float | None,
    footholds: Sequence[float] | None,
    settings: ScheduleSettings,
    path: list[tuple[float, float, float]] | None,
    notes: list[str],
) -> HopSchedule:
    """:func:`schedule_hops` after its validation (``path`` given for explicit footholds)."""
    attempts = 0
    banned: set[tuple[float, float]] = set()
    memo: dict = {}
    last_exc: CourseInfeasibleError | None = None
    while True:
        if footholds is None:
            try:
                path = _path(robot, terrain, float(start_x), float(goal_x), velocity, settings,
                             banned, memo)
            except CourseInfeasibleError:
                if last_exc is not None:  # the other footholds ran out: say what failed first
                    raise last_exc from None
                raise
        try:
            assert path is not None
            hops, speeds, evaluations = _speeds_for(robot, terrain, path, velocity, settings)
            break
        except CourseInfeasibleError as exc:
            attempts += 1
            last_exc = last_exc or exc
            if footholds is not None or attempts > 60 or exc.hop_index >= len(path) - 1:
                raise
            # land hop k elsewhere (another place on its stone, or another stone)
            k = exc.hop_index
            banned.add((round(path[k][0], 6), round(path[k + 1][0], 6)))
    if footholds is None:
        nominal_hops = math.ceil((path[-1][0] - path[0][0]) / settings.step_length - 1e-9)
        if len(path) - 1 > nominal_hops:
            notes.append(
                f"{len(path) - 1} hops instead of the {nominal_hops} the nominal step length "
                f"{settings.step_length:.2f} m would need (the footholds the terrain offers)"
            )
        if attempts:
            notes.append(f"{attempts} foothold sequence(s) rejected by the exact check of the "
                         "stance between hops before this one")
    steps = [h.objective for h in hops]
    for k, nu in enumerate(speeds):
        if abs(nu - velocity) > 1e-9:
            notes.append(
                f"hop {k}: nu = {nu:.2f} m/s instead of {velocity:.2f} (lambda = "
                f"{steps[k].step_length:.3f} m, delta = {steps[k].step_height:+.3f} m)"
            )
    return HopSchedule(
        footholds=tuple((x, y) for x, y, _ in path),
        hops=tuple(hops),
        margins=tuple(m for _, _, m in path),
        evaluations=tuple(evaluations),
        notes=tuple(notes),
    )
