"""The controller's share of the closed loop, this checkout against an older revision.

Runs the section 4.1 closed loop (20 hops, the default simulator and backend) in fresh
interpreters, alternately on this checkout and on an old revision (``--old``: a checkout of
it, e.g. ``git worktree add /tmp/old d2ceb7f`` with its native loop built by
``python -m pinhop.sim.native.build``), best of ``--repeat`` runs each, and prints:

* the real-time factor (simulated seconds per wall second) of each and their ratio;
* the controller's wall time (every call into it: planning, references, schedules) and its
  share of the run's wall time, split by part (:data:`PARTS`): ``touchdown`` (the
  touch-down: impact, held torques, eq. (28), the stance plan and the controller's
  bookkeeping there), ``flight plan`` (planning the next flight), ``tables`` (the flight's
  and the stance's reference tables) and ``rest`` (the calls' entry, phase switches,
  schedules, the constructor's own work); each part's time excludes the parts it calls;
* with ``--reference``, this checkout once more with ``PINHOP_KERNELS=0`` (its Python
  references instead of the compiled kernels), the same numbers;
* how far the new run's footfalls and step lengths are from the old run's (results must not
  change beyond round-off unless a change is deliberate);
* the flight planner alone (a converged section 4.1 plan, as in bench/plan_flight.py): CPU
  microseconds per plan in each revision and their ratio.

The last line is one JSON object with these numbers. Times are the process's CPU time
(``time.process_time``), not wall time: on a shared machine other processes inflate wall
time by a varying factor; the revisions run interleaved and the minimum of each is kept.
"Wall time" below means this CPU time of the (single-threaded) run. The parts are timed by
wrapping the controller's methods of those names (both revisions have them); the wrappers'
clock reads (about 10 per touch-down) are in the times, a few tenths of a millisecond.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent.parent

#: The controller's parts, in the order printed.
PARTS = ("touchdown", "flight plan", "tables", "rest")
#: HoppingController methods timed as each part (those a revision lacks are skipped).
METHODS = {
    "_touchdown": "touchdown",
    "_plan_flight": "flight plan",
    "_flight_table": "tables",
    "_flight_references": "tables",
    "_stance_references": "tables",
}

# Runs inside one revision (PYTHONPATH = its checkout): uses only APIs both revisions have.
_PROBE = textwrap.dedent(
    """
    import json, sys, time
    import numpy as np
    from pinhop.control.hopping import HoppingController
    from pinhop.experiments import paper
    from pinhop.model.robot import load_robot
    from pinhop.sim.log import TOUCHDOWN
    from pinhop.sim.simulator import Simulator, event_driven

    hops, repeat, experiment = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    PARTS = json.loads(sys.argv[4])
    METHODS = json.loads(sys.argv[5])
    make = getattr(paper, experiment + "_config", None) or getattr(paper, experiment)
    robot = load_robot()

    clock = time.process_time  # CPU time: the machine is shared, wall time is not ours

    class Parts:
        # CPU time by part; a part excludes the parts it calls
        def __init__(self, names):
            self.seconds = dict.fromkeys(names, 0.0)
            self.stack, self.mark = [], 0.0
        def enter(self, name):
            now = clock()
            if self.stack:
                self.seconds[self.stack[-1]] += now - self.mark
            self.stack.append(name)
            self.mark = now
        def leave(self):
            now = clock()
            self.seconds[self.stack.pop()] += now - self.mark
            self.mark = now
        def call(self, name, function, *args, **kwargs):
            self.enter(name)
            try:
                return function(*args, **kwargs)
            finally:
                self.leave()

    parts = Parts(PARTS)

    def timed_method(name, function):
        def wrapper(*args, **kwargs):
            return parts.call(name, function, *args, **kwargs)
        return wrapper

    for method, part in METHODS.items():
        function = getattr(HoppingController, method, None)
        if function is not None:
            setattr(HoppingController, method, timed_method(part, function))

    class Timed:
        def __init__(self, inner):
            self.inner = inner
        def reset(self, observation):
            parts.call("rest", self.inner.reset, observation)
        def command(self, observation):
            return parts.call("rest", self.inner.command, observation)
        def schedule(self, observation):
            return parts.call("rest", self.inner.schedule, observation)

    def once():
        config = make(hops)
        for name in parts.seconds:
            parts.seconds[name] = 0.0
        start = clock()
        controller = parts.call(
            "rest", HoppingController, robot, list(config.hops), config.controller
        )
        setup = clock() - start
        q0, v0 = controller.initial_state()
        timed = Timed(controller)
        seen = [0, 0]

        @event_driven
        def stop(observation, events):
            if len(events) != seen[0]:
                seen[1] += sum(1 for e in events[seen[0]:] if e.kind == TOUCHDOWN)
                seen[0] = len(events)
            return seen[1] >= hops

        start = clock()
        result = Simulator(robot, progress=False).run(timed, q0, v0, 60.0, stop=stop)
        cpu = clock() - start
        feet = [r.foothold for r in controller.records if r.foothold is not None]
        return {
            "wall_s": cpu + setup,  # CPU seconds of the run (see the module docstring)
            "controller_s": sum(parts.seconds.values()),
            "parts_s": dict(parts.seconds),
            "simulated_s": float(result.log.t[-1] - result.log.t[0]),
            "footholds": np.asarray(feet).tolist(),
            "failure": None if result.failure is None else str(result.failure),
        }

    once()  # warm up (imports, the compiled model, caches)
    runs = [once() for _ in range(repeat)]
    print(json.dumps(runs))
    """
)


# The flight planner alone (bench/plan_flight.py's converged section 4.1 plan), CPU time.
_PLANNER_PROBE = textwrap.dedent(
    """
    import json, sys, time
    from pinhop.model.robot import load_robot
    from pinhop.planning import flight as F
    robot = load_robot()
    def once():
        return F.plan_flight(robot, F.PAPER_OBJECTIVE, F.PAPER_TAKEOFF, F.PAPER_TOUCHDOWN)
    once()
    best = float("inf")
    for _ in range(int(sys.argv[1])):
        start = time.process_time()
        for _ in range(200):
            once()
        best = min(best, (time.process_time() - start) / 200)
    plan = once()
    print(json.dumps({"us_per_plan": best * 1e6, "theta3dot_td": plan.theta3dot_td,
                      "mu_G": plan.mu_G, "foot_apex": plan.foot_apex}))
    """
)


def _planner_probe(tree: Path, repeat: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run(
        [sys.executable, "-c", _PLANNER_PROBE, str(repeat)],
        capture_output=True, text=True, env=env, cwd=tree, timeout=900,
    )
    if out.returncode != 0:
        raise SystemExit(f"planner probe in {tree} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _probe(tree: Path, hops: int, repeat: int, experiment: str,
           extra_env: dict[str, str] | None = None) -> list[dict]:
    env = {**os.environ, "PYTHONPATH": str(tree), **(extra_env or {})}
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, str(hops), str(repeat), experiment, json.dumps(PARTS),
         json.dumps(METHODS)],
        capture_output=True, text=True, env=env, cwd=tree, timeout=900,
    )
    if out.returncode != 0:
        raise SystemExit(f"probe in {tree} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _best(runs: list[dict]) -> dict:
    """The fastest run, with each part's time the least over all runs (noise only adds)."""
    best = dict(min(runs, key=lambda r: r["wall_s"]))
    best["controller_s"] = min(r["controller_s"] for r in runs)
    best["parts_s"] = {part: min(r["parts_s"][part] for r in runs) for part in PARTS}
    return best


def _report(name: str, run: dict) -> dict:
    """Print one variant's line and its parts; return its summary."""
    rtf = run["simulated_s"] / run["wall_s"]
    share = run["controller_s"] / run["wall_s"]
    print(f"{name}: {run['simulated_s']:.3f} s simulated in {run['wall_s'] * 1e3:.1f} ms "
          f"({rtf:.1f}x real time), controller {run['controller_s'] * 1e3:.1f} ms "
          f"({100 * share:.0f} % of the wall time)")
    parts = run["parts_s"]
    print("  " + ", ".join(
        f"{part} {parts[part] * 1e3:.1f} ms ({100 * parts[part] / run['wall_s']:.0f} %)"
        for part in PARTS
    ))
    return {"realtime_factor": rtf, "wall_s": run["wall_s"],
            "controller_s": run["controller_s"], "controller_share": share,
            "parts_s": parts}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", type=Path, required=True, help="checkout of the old revision")
    parser.add_argument("--hops", type=int, default=20)
    parser.add_argument("--repeat", type=int, default=5, help="runs per round (best is kept)")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds")
    parser.add_argument("--experiment", choices=("steady_state", "transition"),
                        default="steady_state")
    parser.add_argument("--reference", action="store_true",
                        help="also time this checkout with PINHOP_KERNELS=0")
    args = parser.parse_args(argv)
    variants: list[tuple[str, Path, dict[str, str]]] = [
        ("old", args.old.resolve(), {}), ("new", HERE, {}),
    ]
    if args.reference:
        variants.append(("new, Python references", HERE, {"PINHOP_KERNELS": "0"}))
    runs: dict[str, list[dict]] = {name: [] for name, _, _ in variants}
    planner: dict[str, list[dict]] = {"old": [], "new": []}
    for _ in range(args.rounds):
        for name, tree, env in variants:
            runs[name].extend(_probe(tree, args.hops, args.repeat, args.experiment, env))
            if name in planner:
                planner[name].append(_planner_probe(tree, args.repeat))
    best = {name: _best(r) for name, r in runs.items()}
    summary: dict[str, object] = {"experiment": args.experiment, "hops": args.hops}
    for name, run in best.items():
        summary[name] = _report(name, run)
    old, new = best["old"], best["new"]
    ratio = (new["simulated_s"] / new["wall_s"]) / (old["simulated_s"] / old["wall_s"])
    controller_ratio = old["controller_s"] / new["controller_s"]
    feet_old, feet_new = np.asarray(old["footholds"]), np.asarray(new["footholds"])
    n = min(len(feet_old), len(feet_new))
    moved = float(np.abs(feet_new[:n] - feet_old[:n]).max()) if n else float("nan")
    steps_moved = float(np.abs(np.diff(feet_new[:n, 0]) - np.diff(feet_old[:n, 0])).max())
    summary.update(realtime_factor_ratio=ratio, controller_speedup=controller_ratio,
                   footholds=(len(feet_old), len(feet_new)), foothold_change_m=moved,
                   step_length_change_m=steps_moved,
                   failures=(old["failure"], new["failure"]))
    plan_old = min(planner["old"], key=lambda r: r["us_per_plan"])
    plan_new = min(planner["new"], key=lambda r: r["us_per_plan"])
    summary["planner"] = {
        "old_us": plan_old["us_per_plan"], "new_us": plan_new["us_per_plan"],
        "new_over_old": plan_new["us_per_plan"] / plan_old["us_per_plan"],
        "theta3dot_td_change": plan_new["theta3dot_td"] - plan_old["theta3dot_td"],
    }
    print(f"new/old real-time factor: {ratio:.2f}x; controller {controller_ratio:.2f}x faster")
    print("by part, old/new: " + ", ".join(
        f"{part} {old['parts_s'][part] / max(new['parts_s'][part], 1e-12):.2f}x"
        for part in PARTS
    ))
    print(f"flight planner (section 4.1, converged): {plan_old['us_per_plan']:.1f} us old, "
          f"{plan_new['us_per_plan']:.1f} us new ({summary['planner']['new_over_old']:.2f}x); "
          f"theta3dot_td moved {summary['planner']['theta3dot_td_change']:.2g} rad/s")
    print(f"footholds ({n}) moved by at most {moved:.3g} m, step lengths by {steps_moved:.3g} m")
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
