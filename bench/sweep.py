"""Feasibility sweep speed: evaluations per second on one core, speed-up on all cores.

Targets (issue 12): >= 1,000 evaluations/s per core, >= 1.8x on 2 cores, a 100,000-entry
table in under a minute on 2 cores. One run measures, on one random sample around section
4.1's hop (nu, lambda, delta, three shape angles; steady state):

1. one core vs all cores, alternately ``--repeat`` times (best of each, the least
   disturbed by other jobs): ``run_sweep`` with 1 worker (in this process) and with one
   worker per core, ``--rows-speedup`` candidates each; wall time of the whole command
   (pool start-up, chunk files, the final table);
2. the 100,000-entry table on all cores (``--rows``);
3. chunking cost: ``--chunk-rows`` candidates in chunks of 64 and of 1024: the difference
   per extra chunk is what one task costs (sending, receiving, its chunk file).

The machine is shared: the load average and the CPU share the workers got (their CPU
seconds over wall time x workers) are printed with the numbers, and the per-CPU-second
rate of the pool vs one core tells the parallel overhead apart from the load. The last
line is one JSON object.
"""

from __future__ import annotations

import os

# one thread per process, set before numpy loads: "one core" must be one core (OpenBLAS
# would otherwise run some batched solves on both), and the pool's workers get the same
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_name] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from pinhop.feasibility import SweepSpec, run_sweep  # noqa: E402
from pinhop.feasibility.sweep import run_chunk  # noqa: E402

REGION = {
    "velocity": {"range": [0.7, 1.5]},
    "step_length": {"range": [0.3, 0.55]},
    "step_height": {"range": [-0.04, 0.04]},
    "takeoff_theta12": {"range": [36, 48], "unit": "deg"},
    "touchdown_theta23": {"range": [-48, -36], "unit": "deg"},
    "touchdown_theta3": {"range": [74, 86], "unit": "deg"},
}


def spec(rows: int, chunk: int = 1024) -> SweepSpec:
    return SweepSpec.from_dict(
        {"mode": "random", "samples": rows, "seed": 2026, "chunk_size": chunk, "axes": REGION}
    )


def sweep(rows: int, workers: int, folder: Path, chunk: int = 1024):
    out = folder / f"t{rows}-{workers}-{chunk}-{time.monotonic_ns()}.parquet"
    start = time.perf_counter()
    report = run_sweep(spec(rows, chunk), out, workers=workers, progress=False)
    wall = time.perf_counter() - start
    out.unlink()
    return wall, report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows-speedup", type=int, default=32768,
                        help="candidates for the one-core / all-cores comparison")
    parser.add_argument("--repeat", type=int, default=2, help="alternations (best of)")
    parser.add_argument("--rows", type=int, default=100000, help="the big table")
    parser.add_argument("--chunk-rows", type=int, default=8192, help="for the chunking cost")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    load_before = os.getloadavg()[0]
    run_chunk(spec(1024).to_dict(), 0)  # this process's model, built once as a worker's
    n = args.rows_speedup
    serial, parallel = [], []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for _ in range(args.repeat):
            serial.append(sweep(n, 1, folder))
            parallel.append(sweep(n, cores, folder))
        s_wall, s_rep = min(serial, key=lambda x: x[0])
        p_wall, p_rep = min(parallel, key=lambda x: x[0])
        rate, all_rate = n / s_wall, n / p_wall
        speedup = all_rate / rate
        share = p_rep.cpu_seconds / (p_wall * cores)
        per_cpu_one, per_cpu_all = n / s_rep.cpu_seconds, n / p_rep.cpu_seconds
        print(f"one core: {rate:.0f} evaluations/s ({n} candidates, best of {args.repeat}; "
              f"{per_cpu_one:.0f} per CPU second)")
        print(f"{cores} cores: {all_rate:.0f}/s = {speedup:.2f}x one core; the workers got "
              f"{100 * share:.0f} % of the {cores} cores; {per_cpu_all:.0f} per CPU second "
              f"({100 * per_cpu_all / per_cpu_one:.0f} % of one core's)")
        big_wall, big = sweep(args.rows, cores, folder)
        print(f"{args.rows} candidates on {cores} cores: {big_wall:.1f} s "
              f"({big.feasible} feasible), table written")
        small, _ = sweep(args.chunk_rows, cores, folder, 64)
        large, _ = sweep(args.chunk_rows, cores, folder, 1024)
        extra = -(-args.chunk_rows // 64) - -(-args.chunk_rows // 1024)
        per_chunk = (small - large) / extra
        print(f"chunking: {args.chunk_rows} candidates in chunks of 64 {small:.2f} s, of 1024 "
              f"{large:.2f} s: {1e3 * per_chunk:.1f} ms per extra chunk on {cores} workers "
              f"({100 * per_chunk * all_rate / 1024:.1f} % of a 1024-row chunk)")
    load_after = os.getloadavg()[0]
    print(f"load average (1 min): {load_before:.2f} before, {load_after:.2f} after, "
          f"{cores} cores")
    print(json.dumps({
        "evals_per_second_per_core": round(rate, 1),
        "speedup_all_cores": round(speedup, 3),
        "cores": cores,
        "evals_per_cpu_second_one_core": round(per_cpu_one, 1),
        "evals_per_cpu_second_all_cores": round(per_cpu_all, 1),
        "worker_core_share": round(share, 3),
        "rows_table": args.rows,
        "seconds_table_all_cores": round(big_wall, 2),
        "seconds_per_extra_chunk": round(per_chunk, 4),
        "load_average_before": round(load_before, 2),
        "load_average_after": round(load_after, 2),
    }))


if __name__ == "__main__":
    main()
