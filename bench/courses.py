"""Stepping stones: foot placement over seeded random courses, pinhop against a Raibert baseline.

For ``--courses`` seeds (default 20), a random stepping-stone course of ``--hops`` hops
(:func:`pinhop.experiments.course.random_stones`: step lengths uniform in [0.3, 0.5] m,
height changes uniform in [-0.05, 0.05] m, stones 0.24-0.28 m wide, gaps >= 0.1 m). The
hops are chosen before the run (:func:`~pinhop.experiments.footholds.schedule_hops`; a
course it refuses counts as not completed, with its reason); each controller then runs on
the same simulator, the same terrain and the same chosen footholds:

* ``pinhop``: :class:`~pinhop.control.hopping.HoppingController`, each hop aimed from the
  foothold the foot found at the next chosen one;
* ``raibert``: the Raibert-style baseline (:mod:`pinhop.control.raibert`), told the same
  footholds (speed by foot placement, step length through the forward speed, Hodgins &
  Raibert).

A course is completed when every hop lands on its stone with toe and heel on it and every
stance stands (:class:`~pinhop.experiments.course.CourseResult`). The foot placement error
is |actual - chosen| along x over the landed hops. Prints one line per course and
controller, a table side by side, and last one JSON object with at least ``courses``,
``completed``, ``mean_abs_error_mm`` and ``worst_error_mm`` (pinhop's) and the same under
``baseline``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from pinhop.errors import PinhopError
from pinhop.experiments.course import random_stones, run_course
from pinhop.experiments.footholds import schedule_hops
from pinhop.model.robot import load_robot


def _controllers(names: list[str]) -> dict:
    out = {}
    for name in names:
        if name == "pinhop":
            out[name] = None
        elif name == "raibert":
            from pinhop.control.raibert import raibert_for_schedule

            out[name] = raibert_for_schedule
        else:
            raise SystemExit(f"unknown controller {name!r} (pinhop, raibert)")
    return out


def _figures(rows: list[dict]) -> dict:
    errors = np.array([e for r in rows for e in r["errors"]], dtype=float)
    return {
        "courses": len(rows),
        "completed": sum(1 for r in rows if r["completed"]),
        "hops_landed": int(errors.size),
        "mean_abs_error_mm": float(1e3 * np.mean(errors)) if errors.size else None,
        "worst_error_mm": float(1e3 * np.max(errors)) if errors.size else None,
        "not_completed": [
            {"seed": r["seed"], "reason": r["reason"]} for r in rows if not r["completed"]
        ],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--courses", type=int, default=20)
    parser.add_argument("--hops", type=int, default=15)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--controllers", default="pinhop,raibert")
    args = parser.parse_args(argv)
    robot = load_robot()
    controllers = _controllers(args.controllers.split(","))
    rows: dict[str, list[dict]] = {name: [] for name in controllers}
    start = time.perf_counter()
    for seed in range(args.first_seed, args.first_seed + args.courses):
        course = random_stones(seed, hops=args.hops)
        t0 = time.perf_counter()
        try:
            schedule = schedule_hops(robot, course.terrain, course.goal_x, course.velocity,
                                     course.start_x)
        except PinhopError as exc:
            for name in controllers:
                rows[name].append({"seed": seed, "completed": False, "errors": [],
                                   "reason": f"refused before the run: {exc}"})
            print(f"seed {seed:3d}: refused before the run: {exc}", flush=True)
            continue
        t_plan = time.perf_counter() - t0
        for name, factory in controllers.items():
            t1 = time.perf_counter()
            try:
                result = run_course(course, robot, baseline=factory, schedule=schedule)
                errors = [abs(r.error[0]) for r in result.report if math.isfinite(r.error[0])]
                theta = [abs(r.theta3_touchdown - r.theta3_planned) for r in result.report]
                row = {"seed": seed, "completed": result.completed, "errors": errors,
                       "reason": result.reason, "hops": len(schedule.hops),
                       "theta3_worst_deg": math.degrees(max(theta)) if theta else None}
            except PinhopError as exc:
                row = {"seed": seed, "completed": False, "errors": [], "reason": str(exc),
                       "hops": len(schedule.hops), "theta3_worst_deg": None}
            rows[name].append(row)
            e = np.array(row["errors"])
            print(
                f"seed {seed:3d} {name:8s}: {'completed' if row['completed'] else 'FAILED   '} "
                f"{len(e):2d}/{len(schedule.hops)} hops landed, |err x| mean "
                f"{1e3 * e.mean() if e.size else math.nan:7.2f} mm, worst "
                f"{1e3 * e.max() if e.size else math.nan:7.2f} mm  (plan {t_plan:.1f} s, run "
                f"{time.perf_counter() - t1:.1f} s) {row['reason'][:90]}",
                flush=True,
            )
    figures = {name: _figures(r) for name, r in rows.items()}
    print()
    print(f"{'controller':>10} {'completed':>10} {'hops landed':>12} {'mean |err| [mm]':>16} "
          f"{'worst [mm]':>11}")
    for name, f in figures.items():
        mean = f["mean_abs_error_mm"]
        worst = f["worst_error_mm"]
        print(f"{name:>10} {f['completed']:>4d} / {f['courses']:<3d} {f['hops_landed']:>12d} "
              f"{mean if mean is not None else math.nan:16.2f} "
              f"{worst if worst is not None else math.nan:11.2f}")
    print(f"wall time {time.perf_counter() - start:.1f} s")
    out = dict(figures.get("pinhop", next(iter(figures.values()))))
    out["hops_per_course"] = args.hops
    if "raibert" in figures:
        out["baseline"] = figures["raibert"]
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
