"""Soak test of section 4.1: a long closed-loop run in bounded memory, looking for drift.

Runs :func:`pinhop.experiments.paper.steady_state_config` for 20 hops (``--repeat`` times before
and as many after the long runs; the median real-time factor is the reference), 1,000 hops
and ``--hops`` flights (default 10,000), each in a fresh Python process (so that each peak
RSS is that length's own), the log streamed to ``log.npz`` in a temporary folder as
``pinhop run`` does (every row; with ``--memory-rows 0`` by default no rows are kept in
memory besides the chunk in flight). It prints, for the long run,

* the trend of theta3 at touch-down and of the step length: least-squares lines through
  (hop, value) over the hops after the start transient (``--skip``, default 3) [deg/hop,
  m/hop];
* the smallest and largest step length and how many leave 0.40 +- 5 mm;
* the real-time factor of the simulation (simulated time / the simulator's wall time), the
  same per CPU second of the process (simulated time / CPU time of the run: insensitive
  to other processes on a shared machine, where wall times are not comparable) and the
  whole run's wall time (planning, measurement and the log written included);
* the peak RSS (``ru_maxrss`` of the worker process) and the log file's size;

and, as its last line, one JSON object with ``hops``, ``realtime_factor``,
``realtime_factor_20_hops``, ``peak_rss_mb``, ``peak_rss_mb_1000_hops``,
``theta3_drift_deg_per_hop``, ``step_drift_m_per_hop``, the acceptance verdicts and the
per-length details. Exit status 1 when an acceptance bound (issue 11) is missed. Not part
of the test suite: 10,000 hops take a few minutes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

STEP_LENGTH, STEP_TOLERANCE = 0.4, 0.005  # section 4.1 and issue 5's tolerance [m]

#: Acceptance of issue 11 for the long run.
RTF_TOLERANCE = 0.20  # real-time factor within 20 % of the 20-hop run's
RSS_LIMIT_MB = 300.0
RSS_TOLERANCE = 0.10  # peak RSS no higher than the 1,000-hop run's + 10 %
THETA3_DRIFT_LIMIT = 1e-6  # deg per hop


def _trend(values: np.ndarray, skip: int) -> float | None:
    index = np.arange(len(values), dtype=float)
    if len(values) - skip < 2:
        return None
    return float(np.polyfit(index[skip:], values[skip:], 1)[0])


def _check_npz(path: Path, rows: int) -> dict:
    """Members and their header shapes, without reading the arrays (they may be GB)."""
    with zipfile.ZipFile(path) as archive:
        members = {}
        for name in archive.namelist():
            with archive.open(name) as member:
                version = np.lib.format.read_magic(member)
                read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                        else np.lib.format.read_array_header_2_0)
                shape, _, _ = read(member)
                members[name[:-4]] = shape
    row_keys = [k for k, shape in members.items() if shape and shape[0] == rows]
    return {"members": len(members), "row_members": len(row_keys),
            "rows_consistent": all(members[k][0] == rows for k in ("t", "q", "theta3"))}


def worker(hops: int, skip: int, memory_rows: int) -> dict:
    """One run of ``hops`` flights in this process; returns its numbers."""
    from pinhop.experiments.paper import run_experiment, steady_state_config

    with tempfile.TemporaryDirectory(prefix="pinhop-soak-") as folder:
        path = Path(folder) / "log.npz"
        start, cpu_start = time.perf_counter(), time.process_time()
        result = run_experiment(steady_state_config(hops), progress=False, log_path=path,
                                memory_rows=memory_rows)
        ran, cpu = time.perf_counter(), time.process_time() - cpu_start
        result.write_log(path)
        written = time.perf_counter()
        size = path.stat().st_size
        rows = int(result.log.meta["file_rows"])
        check = _check_npz(path, rows)
    theta3 = np.degrees([h.theta3_touchdown for h in result.hops])
    steps = np.array([h.step_length for h in result.hops])
    sim = result.simulation
    failure = sim.failure
    return {
        "hops": len(result.hops),
        "hops_asked": hops,
        "completed": result.ok,
        "failure": None if failure is None else str(failure),
        "simulated_time": sim.simulated_time,
        "sim_wall_time": sim.wall_time,
        "realtime_factor": sim.realtime_factor,
        "run_cpu_time": cpu,
        "realtime_factor_cpu": sim.simulated_time / cpu,
        "run_wall_time": ran - start,
        "log_write_time": written - ran,
        "log_rows": rows,
        "log_mb": size / 1e6,
        "log_check": check,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "theta3_first_deg": float(theta3[0]) if len(theta3) else None,
        "theta3_last_deg": float(theta3[-1]) if len(theta3) else None,
        "theta3_drift_deg_per_hop": _trend(theta3, skip),
        "step_drift_m_per_hop": _trend(steps, skip),
        "step_min": float(steps.min()) if len(steps) else None,
        "step_max": float(steps.max()) if len(steps) else None,
        "steps_out_of_tolerance": int(np.sum(np.abs(steps - STEP_LENGTH) > STEP_TOLERANCE)),
    }


def _spawn(hops: int, skip: int, memory_rows: int) -> dict:
    command = [sys.executable, os.path.abspath(__file__), "--worker", "--hops", str(hops),
               "--skip", str(min(skip, max(hops - 2, 0))), "--memory-rows", str(memory_rows)]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"soak worker for {hops} hops failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    """Run the three lengths and print the comparison; exit 1 if a bound is missed."""
    parser = argparse.ArgumentParser(description="long soak of section 4.1 (issue 11)")
    parser.add_argument("--hops", type=int, default=10_000, help="flights (default 10000)")
    parser.add_argument("--skip", type=int, default=3,
                        help="start-transient hops left out of the trend fits (default 3)")
    parser.add_argument("--repeat", type=int, default=3,
                        help="20-hop runs for the reference real-time factor (median)")
    parser.add_argument("--memory-rows", type=int, default=0,
                        help="rows kept in memory besides the streamed log (default 0)")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.hops < 2 or not 0 <= args.skip <= args.hops - 2 or args.repeat < 1:
        parser.error("need --hops >= 2, 0 <= --skip <= hops - 2 and --repeat >= 1")
    if args.worker:
        print(json.dumps(worker(args.hops, args.skip, args.memory_rows)))
        return 0

    # the 20-hop reference before and after the long runs: the machine's load may change
    short = [_spawn(20, args.skip, args.memory_rows) for _ in range(args.repeat)]
    middle = _spawn(1000, args.skip, args.memory_rows)
    long = _spawn(args.hops, args.skip, args.memory_rows)
    short += [_spawn(20, args.skip, args.memory_rows) for _ in range(args.repeat)]
    rtf_20 = statistics.median(r["realtime_factor"] for r in short)
    rtf_cpu_20 = statistics.median(r["realtime_factor_cpu"] for r in short)
    for run in (*short, middle, long):
        print(f"{run['hops_asked']:6d} hops: {run['simulated_time']:8.1f} s simulated in "
              f"{run['sim_wall_time']:7.2f} s ({run['realtime_factor']:5.1f}x real time), "
              f"run {run['run_wall_time']:7.2f} s + log {run['log_write_time']:6.2f} s "
              f"({run['log_mb']:.0f} MB, {run['log_rows']} rows), "
              f"peak RSS {run['peak_rss_mb']:.0f} MB"
              + ("" if run["completed"] else f", NOT COMPLETED: {run['failure']}"))
    drift = long["theta3_drift_deg_per_hop"]
    print(f"theta3 at touch-down over {long['hops']} hops: first {long['theta3_first_deg']:.4f} "
          f"deg, last {long['theta3_last_deg']:.4f} deg, trend {drift:+.2e} deg/hop; step "
          f"length {1e3 * long['step_min']:.2f}-{1e3 * long['step_max']:.2f} mm, trend "
          f"{long['step_drift_m_per_hop']:+.2e} m/hop, {long['steps_out_of_tolerance']} "
          f"outside 400 +- 5 mm")
    verdicts = {
        "completed": bool(long["completed"] and long["hops"] == args.hops),
        "realtime_factor_within_20_percent":
            abs(long["realtime_factor"] / rtf_20 - 1.0) <= RTF_TOLERANCE,
        "realtime_factor_per_cpu_second_within_20_percent":
            abs(long["realtime_factor_cpu"] / rtf_cpu_20 - 1.0) <= RTF_TOLERANCE,
        "peak_rss_below_300_mb": long["peak_rss_mb"] < RSS_LIMIT_MB,
        "peak_rss_not_above_1000_hops":
            long["peak_rss_mb"] <= (1.0 + RSS_TOLERANCE) * middle["peak_rss_mb"],
        "theta3_drift_below_1e-6_deg_per_hop":
            drift is not None and math.isfinite(drift) and abs(drift) < THETA3_DRIFT_LIMIT,
        "log_consistent": bool(long["log_check"]["rows_consistent"]),
    }
    print("acceptance: " + ", ".join(f"{k} {'ok' if v else 'MISSED'}" for k, v in verdicts.items()))
    print(json.dumps({
        "hops": long["hops"],
        "realtime_factor": long["realtime_factor"],
        "realtime_factor_20_hops": rtf_20,
        "realtime_factor_ratio": long["realtime_factor"] / rtf_20,
        "realtime_factor_cpu": long["realtime_factor_cpu"],
        "realtime_factor_cpu_20_hops": rtf_cpu_20,
        "load_average": os.getloadavg(),
        "peak_rss_mb": long["peak_rss_mb"],
        "peak_rss_mb_1000_hops": middle["peak_rss_mb"],
        "peak_rss_mb_20_hops": statistics.median(r["peak_rss_mb"] for r in short),
        "theta3_drift_deg_per_hop": drift,
        "step_drift_m_per_hop": long["step_drift_m_per_hop"],
        "step_min": long["step_min"],
        "step_max": long["step_max"],
        "steps_out_of_tolerance": long["steps_out_of_tolerance"],
        "run_wall_time": long["run_wall_time"],
        "log_write_time": long["log_write_time"],
        "log_mb": long["log_mb"],
        "completed": long["completed"],
        "failure": long["failure"],
        "acceptance": verdicts,
        "runs": {"20": short, "1000": middle, str(args.hops): long},
    }))
    return 0 if all(verdicts.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
