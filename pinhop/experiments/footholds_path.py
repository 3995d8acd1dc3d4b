"""The graph search for the footholds: a shortest path over (foothold, speed) states.

Part of :mod:`pinhop.experiments.footholds` (step 1 of its module docstring).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinhop.experiments.footholds_candidates import (
    _candidates,
    _feasible_speeds,
    _foot,
    _highest_between,
    check_footholds,
    foothold_margin,
    speed_band,
)
from pinhop.experiments.footholds_settings import CourseInfeasibleError, ScheduleSettings
from pinhop.model.robot import Robot
from pinhop.sim.surfaces import SurfaceTerrain

#: A foothold candidate: (x, y, surface index (-1: the start), margin).
Node = tuple[float, float, int, float]


def _edge(
    robot: Robot,
    terrain: SurfaceTerrain,
    velocity: float,
    settings: ScheduleSettings,
    a: Node,
    b: Node,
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

@dataclass
class _Search:
    """The state of the shortest-path search over (foothold, speed of the hop landing there).

    A hop's speed may differ from the previous one's by at most ``max_velocity_change``.

    Attributes:
        nodes: The footholds by increasing x, the start first.
        xs: Their abscissae [m].
        cost: Per node, the cost of the best path reaching it at each speed.
        back: Per node and speed, the (node, speed) it was reached from.
        hops: Per node, the hops of the latest path that improved it.
        reason: Why each node searched from could not go on (the last refusal).
        keys: The abscissae rounded to 1 um (how banned hops are named).
    """

    nodes: list[Node]
    xs: np.ndarray
    cost: list[dict[float, float]]
    back: list[dict[float, tuple[int, float]]]
    hops: np.ndarray
    reason: dict[int, tuple[str, str]]
    keys: list[float]

    @classmethod
    def start(cls, nodes: list[Node], velocities: tuple[float, ...]) -> _Search:
        """The search before its first hop: the start reached at every speed at no cost."""
        cost: list[dict[float, float]] = [{} for _ in nodes]
        cost[0] = {nu: 0.0 for nu in velocities}
        return cls(
            nodes=nodes,
            xs=np.array([c[0] for c in nodes]),
            cost=cost,
            back=[{} for _ in nodes],
            hops=np.zeros(len(nodes), dtype=int),
            reason={},
            keys=[round(c[0], 6) for c in nodes],
        )


def _nodes(
    robot: Robot, terrain: SurfaceTerrain, start_x: float, goal_x: float,
    settings: ScheduleSettings,
) -> list[Node]:
    """The start and every candidate foothold ahead of it, by increasing x.

    Raises:
        CourseInfeasibleError: The goal lies beyond every foothold.
    """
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
    return nodes


def _land(
    search: _Search, i: int, j: int, speeds: list[float], step_cost: float, velocity: float,
    dv: float, arrivals: dict[float, tuple[float, float | None]],
) -> tuple[bool, bool]:
    """Relax the hop from node ``i`` to ``j`` at each of its ``speeds``.

    ``arrivals`` caches, per speed, the cheapest way ``i`` was reached at a speed within
    ``dv`` of it (node ``i``'s costs do not change while its hops are relaxed: they land
    further on).

    Returns:
        (some speed can follow a speed ``i`` was reached at, the cost of ``j`` improved).
    """
    reached = improved = False
    for nu in speeds:
        found = arrivals.get(nu)
        if found is None:
            best, arg = math.inf, None
            for prev, c in search.cost[i].items():
                if abs(nu - prev) <= dv and c < best:
                    best, arg = c, prev
            found = arrivals[nu] = (best, arg)
        best, arg = found
        if arg is None:
            continue
        reached = True
        total = best + step_cost + ((nu - velocity) / 0.2) ** 2
        if total < search.cost[j].get(nu, math.inf):
            search.cost[j][nu] = total
            search.back[j][nu] = (i, arg)
            improved = True
    return reached, improved


def _hops_from(
    robot: Robot,
    terrain: SurfaceTerrain,
    velocity: float,
    settings: ScheduleSettings,
    search: _Search,
    i: int,
    banned: set[tuple[float, float]] | None,
    memo: dict | None,
) -> tuple[str, str]:
    """Relax every hop from node ``i``; returns why the last refused one was refused."""
    nodes, xs = search.nodes, search.xs
    lo, hi = settings.step_range
    dv = settings.max_velocity_change + 1e-9
    xi = nodes[i][0]
    j_lo = int(np.searchsorted(xs, xi + lo - 1e-9))
    j_hi = int(np.searchsorted(xs, xi + hi + 1e-9))
    why = ("step_length", f"no foothold {lo:.2f}-{hi:.2f} m ahead of x = {xi:.3f} m")
    arrivals: dict[float, tuple[float, float | None]] = {}
    key = search.keys[i]
    for j in range(j_lo, j_hi):
        xj = nodes[j][0]
        if banned and (key, search.keys[j]) in banned:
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
        reached, improved = _land(search, i, j, speeds, step_cost, velocity, dv, arrivals)
        if improved:
            search.hops[j] = search.hops[i] + 1
        if not reached:
            why = ("velocity_change", f"the hop to x = {xj:.3f} m needs a speed more than "
                   f"{settings.max_velocity_change:.2f} m/s from the previous hop's")
    return why


def _best_chain(search: _Search, goal_x: float) -> list[int]:
    """The nodes of the cheapest path to a foothold at or beyond the goal, the start first.

    Raises:
        CourseInfeasibleError: No path reaches the goal (names the furthest node's refusal).
    """
    nodes, xs, cost, hops = search.nodes, search.xs, search.cost, search.hops
    ends = [j for j in range(1, len(nodes)) if xs[j] >= goal_x - 1e-9 and cost[j]]
    if not ends:
        reached_nodes = [i for i in range(len(nodes)) if cost[i]]
        far = max(reached_nodes, key=lambda i: xs[i])
        constraint, text = search.reason.get(far, ("step_length", "no foothold ahead"))
        raise CourseInfeasibleError(
            f"hop {hops[far]} cannot be made: from the foothold at x = {xs[far]:.3f} m "
            f"({constraint}) {text}", int(hops[far]), constraint,
        )
    end = min(ends, key=lambda j: min(cost[j].values()))
    nu = min(cost[end], key=cost[end].get)  # type: ignore[arg-type]
    chain = [end]
    node = end
    while node != 0:
        node, nu = search.back[node][nu]
        chain.append(node)
    return chain[::-1]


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
    """The footholds (x, y, margin) of the cheapest feasible path from the start to the goal.

    ``banned`` holds (x_i, x_j) hops not to take (rounded to 1 um); ``memo`` caches the
    edges between calls on the same nodes.

    Raises:
        CourseInfeasibleError: No path reaches the goal.
    """
    nodes = _nodes(robot, terrain, start_x, goal_x, settings)
    search = _Search.start(nodes, settings.velocities)
    for i in range(len(nodes)):
        if not search.cost[i] or search.xs[i] >= goal_x - 1e-9 and i > 0:
            continue
        search.reason[i] = _hops_from(robot, terrain, velocity, settings, search, i, banned, memo)
    return [(nodes[i][0], nodes[i][1], nodes[i][3]) for i in _best_chain(search, goal_x)]
