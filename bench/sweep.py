"""Feasibility sweep speed: evaluations per second on one core, speed-up on all cores.

Targets (issue 12): >= 1,000 evaluations/s per core, >= 1.8x on 2 cores, a 100,000-entry
table in under a minute on 2 cores. One run measures, on the same random sample around
section 4.1's hop (nu, lambda, delta, three shape angles; steady state):

1. one core: ``Evaluator.evaluate_columns`` chunk after chunk in this process (the model
   built once, as each worker does), ``--serial`` candidates;
2. all cores: ``run_sweep`` on a local process pool, ``--rows`` candidates, the whole
   command's wall time (pool start-up, chunk files, final table included);
3. chunking cost: the same pool on ``--chunk-rows`` candidates with chunks of 64 and of
   1024 rows: the difference per extra chunk is what one task costs to schedule.

The machine's load average is printed with the numbers (other jobs share the cores). The
last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from pinhop.feasibility import Evaluator, SweepSpec, run_sweep
from pinhop.feasibility.sweep import run_chunk

REGION = {
    "velocity": {"range": [0.7, 1.5]},
    "step_length": {"range": [0.3, 0.55]},
    "step_height": {"range": [-0.04, 0.04]},
    "takeoff_theta12": {"range": [36, 48], "unit": "deg"},
    "touchdown_theta23": {"range": [-48, -36], "unit": "deg"},
    "touchdown_theta3": {"range": [74, 86], "unit": "deg"},
}


def spec(rows: int, chunk: int) -> SweepSpec:
    return SweepSpec.from_dict(
        {"mode": "random", "samples": rows, "seed": 2026, "chunk_size": chunk, "axes": REGION}
    )


def one_core(rows: int) -> tuple[float, dict]:
    s = spec(rows, 1024)
    settings = s.to_dict()
    run_chunk(settings, 0)  # build this process's model (as a worker does once)
    evaluator = Evaluator()
    status: dict[str, int] = {}
    start = time.perf_counter()
    for c in range(s.chunk_count):
        cols = s.chunk_columns(c)
        cols.pop("index")
        out = evaluator.evaluate_columns(cols)
        for k, v in zip(*np.unique(out["status"], return_counts=True), strict=True):
            status[str(k)] = status.get(str(k), 0) + int(v)
    return rows / (time.perf_counter() - start), status


def pool(rows: int, chunk: int, workers: int, folder: Path) -> float:
    start = time.perf_counter()
    run_sweep(spec(rows, chunk), folder / f"t{rows}-{chunk}.parquet", workers=workers,
              progress=False)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--serial", type=int, default=20000, help="candidates on one core")
    parser.add_argument("--rows", type=int, default=100000, help="candidates on all cores")
    parser.add_argument("--chunk-rows", type=int, default=8192, help="for the chunking cost")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    load_before = os.getloadavg()[0]
    rate, status = one_core(args.serial)
    print(f"one core: {rate:.0f} evaluations/s over {args.serial} candidates "
          f"({', '.join(f'{k} {v}' for k, v in sorted(status.items()))})")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        wall = pool(args.rows, 1024, cores, folder)
        all_rate = args.rows / wall
        speedup = all_rate / rate
        print(f"{cores} cores: {args.rows} candidates in {wall:.1f} s ({all_rate:.0f}/s, "
              f"{speedup:.2f}x one core), table written")
        small = pool(args.chunk_rows, 64, cores, folder)
        big = pool(args.chunk_rows, 1024, cores, folder)
        extra = -(-args.chunk_rows // 64) - -(-args.chunk_rows // 1024)
        per_chunk = (small - big) / extra
        print(f"chunking: {args.chunk_rows} candidates in chunks of 64: {small:.2f} s, of 1024: "
              f"{big:.2f} s -> {1e3 * per_chunk:.1f} ms per extra chunk "
              f"({100 * per_chunk * rate / 1024:.1f} % of a 1024-row chunk's work)")
    load_after = os.getloadavg()[0]
    print(f"load average (1 min) before {load_before:.2f}, after {load_after:.2f} on {cores} cores")
    print(json.dumps({
        "evals_per_second_per_core": round(rate, 1),
        "speedup_all_cores": round(speedup, 3),
        "cores": cores,
        "rows_all_cores": args.rows,
        "seconds_all_cores": round(wall, 2),
        "evals_per_second_all_cores": round(all_rate, 1),
        "seconds_per_extra_chunk": round(per_chunk, 4),
        "status_one_core": status,
        "load_average_before": round(load_before, 2),
        "load_average_after": round(load_after, 2),
    }))


if __name__ == "__main__":
    main()
