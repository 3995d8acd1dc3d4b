"""Soak test of section 4.1: 200 hops closed loop, looking for drift.

Runs :func:`pinhop.experiments.paper.steady_state` for ``--hops`` flights (default 200) on
the default ground, controller and integrator steps, then prints

* the trend of theta3 at touch-down: a least-squares line through (hop, theta3_td) over the
  hops after the start transient (``--skip``, default 3), in degrees per hop (the issue's
  acceptance: below 0.01 deg per hop in magnitude);
* the smallest and largest step length over every hop, and how many leave 0.40 +- 5 mm;
* the real-time factor of the whole closed loop;

and, as its last line, one JSON object with ``hops``, ``theta3_trend_deg_per_hop``,
``step_min``, ``step_max``, ``realtime_factor`` (plus ``completed``, ``failure``,
``steps_out_of_tolerance``). Not part of the test suite: it takes tens of seconds.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from pinhop.experiments.paper import run_experiment, steady_state

STEP_LENGTH, STEP_TOLERANCE = 0.4, 0.005  # section 4.1 and the tolerance [m]


#: Acceptance of issue 5: theta3 at touch-down trends by less than this [deg/hop].
TREND_LIMIT_DEG_PER_HOP = 0.01


def main(argv: list[str] | None = None) -> int:
    """Run the soak and print the trend; exit 1 if the run failed."""
    parser = argparse.ArgumentParser(description="200-hop soak of section 4.1")
    parser.add_argument("--hops", type=int, default=200, help="number of flights (default 200)")
    parser.add_argument(
        "--skip", type=int, default=3, help="start-transient hops left out of the trend fit"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.hops < 2 or not 0 <= args.skip <= args.hops - 2:
        parser.error("need --hops >= 2 and 0 <= --skip <= hops - 2")
    result = run_experiment(steady_state(args.hops), progress=False if args.quiet else None)
    hops = result.hops
    index = np.array([h.index for h in hops], dtype=float)
    theta3 = np.degrees([h.theta3_touchdown for h in hops])
    steps = np.array([h.step_length for h in hops])
    fit = slice(args.skip, None)
    trend = math.nan
    if index[fit].size >= 2:
        trend = float(np.polyfit(index[fit], theta3[fit], 1)[0])
    outside = int(np.sum(np.abs(steps - STEP_LENGTH) > STEP_TOLERANCE))
    failure = result.simulation.failure
    print(f"section 4.1 soak: {len(hops)} of {args.hops} hops"
          + ("" if failure is None else f", FAILED at {failure}"))
    if len(hops):
        print(f"theta3 at touch-down: first {theta3[0]:.4f} deg, last {theta3[-1]:.4f} deg, "
              f"trend {trend:+.2e} deg/hop over hops {args.skip}..{len(hops) - 1}")
        print(f"step length: min {1e3 * steps.min():.2f} mm (hop {int(np.argmin(steps))}), "
              f"max {1e3 * steps.max():.2f} mm (hop {int(np.argmax(steps))}), "
              f"{outside} outside {1e3 * STEP_LENGTH:.0f} +- {1e3 * STEP_TOLERANCE:.0f} mm")
    sim = result.simulation
    print(f"{sim.simulated_time:.2f} s simulated in {sim.wall_time:.2f} s "
          f"({sim.realtime_factor:.1f}x real time)")
    print(json.dumps({
        "hops": len(hops),
        "theta3_trend_deg_per_hop": None if math.isnan(trend) else trend,
        "step_min": float(steps.min()) if len(hops) else None,
        "step_max": float(steps.max()) if len(hops) else None,
        "realtime_factor": sim.realtime_factor,
        "steps_out_of_tolerance": outside,
        "completed": result.ok,
        "failure": None if failure is None else str(failure),
    }))
    drifting = not math.isnan(trend) and abs(trend) >= TREND_LIMIT_DEG_PER_HOP
    return 0 if (result.ok and outside == 0 and not drifting) else 1


if __name__ == "__main__":
    sys.exit(main())
