"""Course generators: stairs, ramps, stepping stones and seeded random stones.

Part of :mod:`pinhop.experiments.course`.
"""

from __future__ import annotations

import math

import numpy as np

from pinhop.experiments.course_files import Course
from pinhop.sim.surfaces import Surface, SurfaceTerrain


def stairs(steps: int = 5, rise: float = 0.05, tread: float = 0.4, name: str = "") -> Course:
    """Flat ground, ``steps`` treads of ``rise`` each (negative: down), flat ground."""
    first = 1.0
    surfaces = [Surface(-0.5, first, 0.0, 0.0, "start")]
    for k in range(steps):
        h = rise * (k + 1)
        surfaces.append(Surface(first + tread * k, first + tread * (k + 1), h, h, f"tread {k + 1}"))
    end = first + tread * steps
    top = rise * steps
    surfaces.append(Surface(end, end + 1.5, top, top, "landing"))
    return Course(name or ("stairs_up" if rise > 0 else "stairs_down"), SurfaceTerrain(surfaces),
                  goal_x=end + 0.8, start_x=0.0)


def ramp(angle_deg: float = 10.0, length: float = 1.6, name: str = "ramp") -> Course:
    """Flat, a ramp up at ``angle_deg``, a flat top, a ramp down, flat."""
    rise = length * math.tan(math.radians(angle_deg))
    a = 0.8
    surfaces = [
        Surface(-0.5, a, 0.0, 0.0, "start"),
        Surface(a, a + length, 0.0, rise, "up"),
        Surface(a + length, a + length + 0.8, rise, rise, "top"),
        Surface(a + length + 0.8, a + 2 * length + 0.8, rise, 0.0, "down"),
        Surface(a + 2 * length + 0.8, a + 2 * length + 2.5, 0.0, 0.0, "end"),
    ]
    return Course(name, SurfaceTerrain(surfaces), goal_x=a + 2 * length + 1.6, start_x=0.0)


def stepping_stones(
    centres: list[float], heights: list[float], width: float = 0.26, name: str = "stones",
    velocity: float = 1.0,
) -> Course:
    """A start platform, then stones of ``width`` centred at ``centres`` with gaps."""
    surfaces = [Surface(-0.6, 0.11, 0.0, 0.0, "start")]
    for k, (c, h) in enumerate(zip(centres, heights, strict=True)):
        surfaces.append(Surface(c - 0.5 * width, c + 0.5 * width, h, h, f"stone {k + 1}"))
    # the start foothold: heel 0.05 and toe 0.15 on the platform, centred in its last 0.22 m
    # the goal: onto the last stone (its first foothold with the heel on it)
    return Course(name, SurfaceTerrain(surfaces), goal_x=surfaces[-1].x0 + 0.06, start_x=-0.05,
                  velocity=velocity)


def random_stones(
    seed: int,
    hops: int = 15,
    step_range: tuple[float, float] = (0.3, 0.5),
    height_range: tuple[float, float] = (-0.05, 0.05),
    min_gap: float = 0.1,
    width_range: tuple[float, float] = (0.24, 0.28),
) -> Course:
    """A seeded random stepping-stone course of ``hops`` hops.

    Stone k + 1's centre is stone k's plus a step length drawn uniformly from
    ``step_range``, its height stone k's plus a drawn delta, its width from ``width_range``;
    a step is redrawn until the gap between the stones is at least ``min_gap``.
    """
    rng = np.random.default_rng(seed)
    centres, heights, widths = [0.0], [0.0], [0.22]
    for _ in range(hops):
        while True:
            lam = float(rng.uniform(*step_range))
            w = float(rng.uniform(*width_range))
            if lam - 0.5 * (w + widths[-1]) >= min_gap:
                break
        centres.append(centres[-1] + lam)
        heights.append(heights[-1] + float(rng.uniform(*height_range)))
        widths.append(w)
    surfaces = [Surface(-0.6, 0.11, 0.0, 0.0, "start")]
    for k in range(1, hops + 1):
        c, h, w = centres[k], heights[k], widths[k]
        surfaces.append(Surface(c - 0.5 * w, c + 0.5 * w, h, h, f"stone {k}"))
    return Course(f"random_stones_{seed}", SurfaceTerrain(surfaces),
                  goal_x=surfaces[-1].x0 + 0.06, start_x=-0.05)
