"""The reference tables compiled against their Python reference, side by side in one process.

Runs the section 4.1 closed loop (``--hops`` hops, default 20, with bench/simulate.py's
timed controller proxy) alternately with the compiled table kernels and with the Python
tables (the fallback the controller uses when the kernels library is not built), best of
``--repeat`` runs each, and prints for each: the controller's time per run (every call into
it), the run's time and the controller's share of it, the tables' time inside it; then the
ratio, the footfalls' largest difference between the two, and the tables alone (a section
4.1 flight and stance table per call). The last line is one JSON object with these numbers.

The loop's times are CPU time (``time.process_time``; the minimum over the runs), as in
bench/controller.py: on a shared machine other processes inflate wall time by a varying
factor (the run's wall time is printed beside). ``PINHOP_KERNELS=0`` switches every
compiled kernel off in the Python runs, so the take-off states
(``FlightPlan.takeoff_state_q_v_a``) differ too.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import sys
import time
import timeit
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from pinhop.control import hopping, tables
from pinhop.model.robot import load_robot
from pinhop.native import tables as native

_SPEC = importlib.util.spec_from_file_location(
    "_bench_simulate", Path(__file__).with_name("simulate.py")
)
assert _SPEC is not None and _SPEC.loader is not None
simulate = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = simulate  # (its dataclasses look their module up)
_SPEC.loader.exec_module(simulate)


#: Wall time spent building tables in the current run [s], and the tables built.
SPENT = [0.0, 0]


def _timed(function):  # noqa: ANN001, ANN202 - a wrapper
    def wrapper(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        start = time.process_time()
        try:
            return function(*args, **kwargs)
        finally:
            SPENT[0] += time.process_time() - start
            SPENT[1] += 1

    return wrapper


class _CpuClock:
    """bench/simulate.py's ``time`` module with CPU time for its wall clock (its proxies)."""

    perf_counter = staticmethod(time.process_time)


@contextmanager
def python_tables(on: bool):  # noqa: ANN201 - a context manager
    """Within it, the controller builds its tables in Python when ``on``, timed."""
    saved = hopping.flight_table, hopping.stance_table, os.environ.get("PINHOP_KERNELS")
    simulate.time = _CpuClock  # the controller's time in CPU seconds
    if on:
        os.environ["PINHOP_KERNELS"] = "0"  # pinhop.native's switch to the Python paths
    hopping.flight_table, hopping.stance_table = _timed(saved[0]), _timed(saved[1])
    SPENT[:] = [0.0, 0]
    try:
        yield
    finally:
        hopping.flight_table, hopping.stance_table = saved[0], saved[1]
        simulate.time = time
        if saved[2] is None:
            os.environ.pop("PINHOP_KERNELS", None)
        else:
            os.environ["PINHOP_KERNELS"] = saved[2]


def _closed_loop(robot, hops: int, repeat: int) -> dict[str, dict[str, float]]:
    duration = 0.5 * (hops + 2)
    runs: dict[str, list] = {"python": [], "compiled": []}
    for _ in range(repeat):
        for mode in runs:
            with python_tables(mode == "python"):
                start = time.process_time()
                result = simulate.run(robot, "steady", hops, duration)
                cpu = time.process_time() - start
                spent = SPENT[0]
            seconds, calls = simulate.CONTROLLER_SECONDS[id(result)]
            runs[mode].append((result, seconds, calls, spent, cpu))
    out: dict[str, dict[str, float]] = {}
    for mode, rows in runs.items():
        result = min(rows, key=lambda r: r[0].wall_time)[0]
        controller = min(r[1] for r in rows)
        cpu = min(r[4] for r in rows)
        out[mode] = {
            "controller_ms": 1e3 * controller, "run_ms": 1e3 * cpu,
            "wall_ms": 1e3 * min(r[0].wall_time for r in rows),
            "share": controller / cpu, "calls": rows[0][2],
            "tables_ms": 1e3 * min(r[3] for r in rows),
            "hops": len(simulate.footfalls(result)),
        }
        out[mode]["_result"] = result  # type: ignore[assignment]
    return out


def _tables_alone(robot, repeat: int) -> dict[str, float]:
    from pinhop.experiments.paper import run_experiment, steady_state_config

    records = run_experiment(steady_state_config(2), robot, progress=False).records
    flight, stance = records[1].flight, records[0].stance
    params = robot.params
    jobs = {
        "flight_python_us": lambda: tables.flight_table_python(params, flight, 2e-3, True),
        "flight_compiled_us": lambda: tables.flight_table(params, flight, 2e-3, True),
        "stance_python_us": lambda: tables.stance_table_python(params, stance, 2e-3, True),
        "stance_compiled_us": lambda: tables.stance_table(params, stance, 2e-3, True),
    }
    out = {}
    for name, job in jobs.items():
        out[name] = 1e6 * min(timeit.repeat(job, number=50, repeat=repeat)) / 50
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hops", type=int, default=20)
    parser.add_argument("--repeat", type=int, default=5, help="runs per mode (best is kept)")
    args = parser.parse_args(argv)
    if not native.available():
        print("the kernels library is not built: nothing to compare", file=sys.stderr)
        return 1
    robot = load_robot()
    loop = _closed_loop(robot, args.hops, args.repeat)
    results = {mode: loop[mode].pop("_result") for mode in loop}
    for mode, row in loop.items():
        print(f"{mode:>8} tables: controller {row['controller_ms']:.1f} ms per run "
              f"({row['calls']} calls) of {row['run_ms']:.1f} ms: {100 * row['share']:.1f} %; "
              f"the tables {row['tables_ms']:.1f} ms of it (wall {row['wall_ms']:.1f} ms)")
    ratio = loop["python"]["controller_ms"] / loop["compiled"]["controller_ms"]
    moved = float(np.abs(simulate.footfalls(results["python"])
                         - simulate.footfalls(results["compiled"])).max())
    print(f"controller python / compiled: {ratio:.2f}; footfalls differ by {moved:.2e} m")
    alone = _tables_alone(robot, args.repeat)
    print("tables alone [us per call]: " + ", ".join(f"{k} {v:.0f}" for k, v in alone.items()))
    print(json.dumps({"closed_loop": loop, "controller_ratio": ratio, "footfall_m": moved,
                      "tables": alone}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
