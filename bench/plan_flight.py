"""Speed of the flight planner (section 3.2.3) against shooting with the true dynamics.

Times one complete section 4.1 plan (median of many single calls, one process, one thread):
the paper's update at n = 2, the paper's update run to |theta3_real - theta3_td| < 1e-6 rad,
and the default secant update to the same tolerance, with the compiled planner core when the
kernels library is built (``PINHOP_KERNELS=0``: the Python passes), and the secant update on
the Python passes (``FlightPlanner(compiled=False)``, the reference). Then solves the same
boundary-value problem the way one would without the paper's Chaplygin trick: scipy
root-finding on theta3dot_td, each evaluation integrating the floating-base flight dynamics
with Pinocchio ABA, the joints forced along zeta12(t), zeta23(t) by computed torque. Prints
the ratio.

The last line is one JSON object (``us_per_plan_converged``, ``passes_converged``,
``us_per_plan_paper``, ``ratio_vs_shooting``, ...).

``--against DIR`` also times the converged plan of another checkout (e.g. the old commit:
``git archive d2ceb7f | tar -x -C /tmp/old``) side by side with this one: fresh
interpreters, alternating, ``--rounds`` rounds, the CPU time per plan (``time.process_time``:
on a shared machine wall time is inflated by other processes) and the best of each side,
and prints the ratio old / new (>= 1: this checkout is no slower).

``--closed-loop R`` also times the planner inside the section 4.1 closed loop (20 hops), the
Python passes against the compiled core, alternating in one process, best of R.

Usage: ``python bench/plan_flight.py [--repeats N] [--against DIR [--rounds R]]
[--closed-loop R]``
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core: no BLAS threads

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import textwrap  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402
from scipy.optimize import root_scalar  # noqa: E402

from pinhop.model.coordinates import q_to_paper  # noqa: E402
from pinhop.model.robot import load_robot  # noqa: E402
from pinhop.planning.flight import (  # noqa: E402
    PAPER_OBJECTIVE,
    PAPER_TAKEOFF,
    PAPER_TOUCHDOWN,
    FlightPlan,
    FlightPlanner,
    FlightSettings,
    plan_flight,
    planner_for,
)


def median_us(fn, repeats: int) -> float:
    """Median wall time of single calls of ``fn`` [us], after a warm-up."""
    for _ in range(min(200, repeats)):
        fn()
    samples = []
    clock = time.perf_counter_ns
    for _ in range(repeats):
        t0 = clock()
        fn()
        samples.append(clock() - t0)
    return statistics.median(samples) / 1000.0


def simulate_theta3(robot, plan: FlightPlan, rtol: float) -> float:
    """theta3 at touch-down of the free flight, joints forced along the plan (ABA + CTC)."""
    model = robot.model
    data = model.createData()
    nv = model.nv
    q0, v0, _ = plan.takeoff_state_q_v_a()
    zero = np.zeros(nv)

    def rhs(t, y):
        dq, v = y[:nv], y[nv:]
        q = pin.integrate(model, q0, dq)
        jac = pin.dIntegrate(model, q0, dq, pin.ArgumentPosition.ARG1)
        a_free = pin.aba(model, data, q, v, zero).copy()
        minv = pin.computeMinverse(model, data, q)
        minv = np.triu(minv) + np.triu(minv, 1).T
        zdd12, zdd23 = plan.knee_hip_angles(t, 2)
        # computed torque: the knee and hip torques that give the planned joint accelerations
        tau = np.linalg.solve(minv[3:, 3:], np.array([zdd12, zdd23]) - a_free[3:])
        a = a_free + minv[:, 3:] @ tau
        return np.concatenate((np.linalg.solve(jac, v), a))

    sol = solve_ivp(rhs, (0.0, plan.T_fl), np.concatenate((zero, v0)), method="DOP853",
                    rtol=rtol, atol=1e-12)
    q_end = pin.integrate(model, q0, sol.y[:nv, -1])
    return q_to_paper(q_end).theta3


def shooting(robot, rtol: float = 1e-10) -> tuple[float, int, float]:
    """Root-find theta3dot_td on the simulated flight; returns (rate, evaluations, residual)."""
    # same trajectories for a given rate as the planner's (boundary solves, quintics, pull-up);
    # only the integration of the body angle is replaced by the dynamics
    one_pass = FlightSettings(update="paper", max_passes=1, ground_tolerance=1.0)

    def residual(rate: float) -> float:
        plan = plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
                           settings=one_pass, theta3dot_td_guess=rate)
        return simulate_theta3(robot, plan, rtol) - PAPER_TOUCHDOWN.theta3

    start = (PAPER_TOUCHDOWN.theta3 - PAPER_TAKEOFF.theta3) / 0.2  # a guess, eq. (15)-like
    sol = root_scalar(residual, x0=start, x1=start + 0.1, method="secant", xtol=1e-9)
    return float(sol.root), int(sol.function_calls), residual(float(sol.root))


# The converged section 4.1 plan in one revision (PYTHONPATH = its checkout), CPU time: the
# API both revisions share.
_PROBE = textwrap.dedent(
    """
    import json, sys, time
    from pinhop.model.robot import load_robot
    from pinhop.planning import flight as F
    robot = load_robot()
    def once():
        return F.plan_flight(robot, F.PAPER_OBJECTIVE, F.PAPER_TAKEOFF, F.PAPER_TOUCHDOWN)
    for _ in range(200):
        once()
    best = float("inf")
    for _ in range(int(sys.argv[1])):
        start = time.process_time()
        for _ in range(500):
            once()
        best = min(best, (time.process_time() - start) / 500)
    plan = once()
    print(json.dumps({"us_per_plan": best * 1e6, "theta3dot_td": plan.theta3dot_td}))
    """
)


def side_by_side(old: Path, rounds: int, repeats: int = 5) -> dict:
    """CPU us per converged plan in ``old`` and this checkout, alternating, best of each."""
    here = Path(__file__).resolve().parent.parent
    best = {"old": float("inf"), "new": float("inf")}
    rates = {}
    for _ in range(max(1, rounds)):
        for side, tree in (("old", old.resolve()), ("new", here)):
            env = {**os.environ, "PYTHONPATH": str(tree)}
            done = subprocess.run([sys.executable, "-c", _PROBE, str(repeats)], cwd=tree,
                                  env=env, capture_output=True, text=True, check=False)
            if done.returncode != 0:
                raise SystemExit(f"timing {tree} failed:\n{done.stderr[-2000:]}")
            out = json.loads(done.stdout.strip().splitlines()[-1])
            best[side] = min(best[side], out["us_per_plan"])
            rates[side] = out["theta3dot_td"]
    ratio = best["old"] / best["new"]
    print(f"side by side (converged plan, CPU, best of {rounds} rounds): old {best['old']:.1f} "
          f"us, new {best['new']:.1f} us: ratio old/new {ratio:.2f} "
          f"(theta3dot_td moved {rates['new'] - rates['old']:.2g} rad/s)")
    return {"old": str(old), "old_us": best["old"], "new_us": best["new"],
            "ratio_old_over_new": ratio, "theta3dot_td_change": rates["new"] - rates["old"]}


def closed_loop(robot, rounds: int) -> dict:
    """CPU time of the flight planner inside the section 4.1 closed loop (20 hops).

    The Python passes and the compiled core alternate in one process (each run's planner
    calls timed with ``time.thread_time``; best of ``rounds`` each): the planner's share of
    the controller as the closed loop sees it (cold caches, interleaved with the simulator).
    """
    from pinhop.experiments.paper import run_experiment, steady_state_config

    planners = {"python": FlightPlanner(robot, compiled=False), "compiled": planner_for(robot)}
    spent = [0.0, 0]
    plan = FlightPlanner.plan

    def timed(self, *args, **kwargs):
        start = time.thread_time()
        try:
            return plan(self, *args, **kwargs)
        finally:
            spent[0] += time.thread_time() - start
            spent[1] += 1

    best = {name: (math.inf, 0) for name in planners}
    FlightPlanner.plan = timed
    try:
        for _ in range(max(1, rounds)):
            for name, planner in planners.items():
                robot.__dict__["_flight_planner"] = planner  # what planner_for hands out
                spent[:] = [0.0, 0]
                run_experiment(steady_state_config(), robot=robot, progress=False)
                best[name] = min(best[name], (spent[0], spent[1]))
    finally:
        FlightPlanner.plan = plan
        robot.__dict__["_flight_planner"] = planners["compiled"]
    (py_s, n), (c_s, _) = best["python"], best["compiled"]
    print(f"closed loop (section 4.1, 20 hops, best of {rounds}): flight planner CPU "
          f"{py_s * 1e3:.2f} ms (Python passes) vs {c_s * 1e3:.2f} ms (compiled) in {n} "
          f"plans: ratio {py_s / c_s:.2f}")
    return {"python_ms": py_s * 1e3, "compiled_ms": c_s * 1e3, "plans": n}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3000, help="timed calls per variant")
    parser.add_argument("--shooting-repeats", type=int, default=3, help="timed shooting solves")
    parser.add_argument("--against", type=Path, default=None,
                        help="a checkout to time side by side with this one (see the doc)")
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds (--against)")
    parser.add_argument("--closed-loop", type=int, default=0, metavar="R",
                        help="also time the planner inside the 4.1 closed loop, R rounds")
    args = parser.parse_args()

    robot = load_robot()
    variants = {
        "paper n=2": FlightSettings(update="paper", max_passes=2),
        "paper to 1e-6": FlightSettings(update="paper", max_passes=50),
        "secant to 1e-6": FlightSettings(update="secant"),
    }
    results = {}
    python_planner = FlightPlanner(robot, compiled=False)  # the reference passes, for a ratio
    print(f"compiled planner core: {'yes' if planner_for(robot).compiled else 'no'}")
    print(f"{'variant':<16} {'us/plan':>9} {'passes':>7} {'|residual| [rad]':>17}")
    for name, settings in {**variants, "secant, Python": FlightSettings(update="secant")}.items():
        planner = python_planner if name.endswith("Python") else planner_for(robot)

        def call(settings=settings, planner=planner):
            return planner.plan(PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
                                settings=settings)

        plan = call()
        us = median_us(call, args.repeats)
        results[name] = (us, plan)
        print(f"{name:<16} {us:9.1f} {plan.passes:7d} {abs(plan.residual):17.2e}")

    times = []
    for _ in range(args.shooting_repeats):
        t0 = time.perf_counter()
        rate, evaluations, res = shooting(robot)
        times.append(time.perf_counter() - t0)
    shoot_us = statistics.median(times) * 1e6
    converged_us, converged = results["secant to 1e-6"]
    ratio = shoot_us / converged_us
    print(f"{'shooting (ABA)':<16} {shoot_us:9.0f} {evaluations:7d} {abs(res):17.2e}"
          "   (scipy secant on theta3dot_td, DOP853 rtol 1e-10)")
    print(f"shooting / planner: {ratio:.0f}x; theta3dot_td: planner {converged.theta3dot_td:.9f}, "
          f"shooting {rate:.9f} rad/s")
    against = None if args.against is None else side_by_side(args.against, args.rounds)
    loop = closed_loop(robot, args.closed_loop) if args.closed_loop else None
    print(json.dumps({
        "side_by_side": against,
        "closed_loop_planner": loop,
        "us_per_plan_converged": round(converged_us, 2),
        "passes_converged": converged.passes,
        "residual_converged": abs(converged.residual),
        "us_per_plan_converged_python_passes": round(results["secant, Python"][0], 2),
        "us_per_plan_paper": round(results["paper n=2"][0], 2),
        "passes_paper": results["paper n=2"][1].passes,
        "us_per_plan_paper_converged": round(results["paper to 1e-6"][0], 2),
        "passes_paper_converged": results["paper to 1e-6"][1].passes,
        "us_per_shooting": round(shoot_us, 1),
        "shooting_evaluations": evaluations,
        "ratio_vs_shooting": round(ratio, 1),
        "theta3dot_td_planner_minus_shooting": converged.theta3dot_td - rate,
        "target_us": 100.0,
    }))


if __name__ == "__main__":
    main()
