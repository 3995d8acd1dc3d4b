"""Robustness of the closed loop (issue 13): pushes, a wrong model, soft ground, noisy sensors.

Runs section 4.1 (the controller keeps the nominal model) under each scenario of issue 13's
acceptance and prints one row per scenario and controller: completed, the mean step error
over the last 100 hops, the worst step error, and the hops the worst disturbance needed
until every later step was within 5 mm of the objective (``-``: never, or the run failed).
Then a capture map per controller: an impulse on the body over 10 ms at each phase of a hop
(x: flight 0-1, the stance after it 1-2) and of each size (y, N s), recovered (the run
completes and the steps are back within 5 mm within 3 hops) or not, as a PNG (matplotlib,
imported here only: pinhop never imports it).

Controllers (``--controller``): ``baseline`` is ``ControllerSettings()`` (the defaults, the
paper's controller with the foothold loop and the sinkage compensation); ``robust`` turns
on the additions of :mod:`pinhop.control.robust`; ``recovery`` is ``robust`` with the push
recovery of :mod:`pinhop.control.recovery` (``replan_flight``, ``recovery_objectives``);
``stance`` adds the stance watch of :mod:`pinhop.control.stance_recovery` (``stance_watch``);
``landing`` is :func:`pinhop.control.robust.landing_settings` and ``combined`` (the robust
controller, issue 13's one profile) :func:`pinhop.control.robust.combined_settings`. All
run in one invocation so the numbers compare side by side; the cost of the recovery's watch
(its schedules expire every ``check_period``) shows in the nominal rows' wall times.

The last line is one JSON object: ``{"scenarios": [{"name", "controller", "completed",
"mean_error_mm", "worst_error_mm", "hops_to_recover"}, ...]}``.

    python bench/robustness.py                  # the full grid, all three controllers
    python bench/robustness.py --quick          # fewer hops and a coarse capture map
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

from pinhop.control.hopping import ControllerSettings
from pinhop.experiments.scenario import Scenario, TerrainSurprise, run_scenario
from pinhop.model.robot import load_robot
from pinhop.sim.disturbance import Push
from pinhop.sim.ground import GroundParameters
from pinhop.sim.mismatch import RobotMismatch
from pinhop.sim.sensors import SensorModel

#: Hop of a push in the push scenarios and the capture map (the loop has settled by then).
PUSH_HOP = 8
#: Hops of a push run (enough to see the recovery).
PUSH_RUN = 20


def controllers() -> dict[str, ControllerSettings]:
    """The controllers compared."""
    out = {"baseline": ControllerSettings()}
    try:
        from pinhop.control.robust import robust_settings
    except ImportError:  # before the robust controller exists
        return out
    out["robust"] = robust_settings()
    out["recovery"] = dataclasses.replace(out["robust"], replan_flight=True,
                                          recovery_objectives=True)
    out["stance"] = dataclasses.replace(out["recovery"], stance_watch=True)  # + stance watch
    try:
        from pinhop.control.robust import landing_settings
    except ImportError:  # before the landing of issue 13's timing items
        return out
    out["landing"] = landing_settings()
    try:
        from pinhop.control.robust import combined_settings
    except ImportError:  # before the one profile of every row
        return out
    out["combined"] = combined_settings()
    out["combined-no-stance"] = dataclasses.replace(out["combined"], stance_watch=False)
    return out


def scenarios(settings: ControllerSettings, hops: int, noise_seed: int = 1) -> list[Scenario]:
    """Issue 13's acceptance grid for one controller."""

    def steady(name: str, count: int = hops, ground: GroundParameters | None = None,
               controller: ControllerSettings = settings, **kwargs: object) -> Scenario:
        return Scenario.steady(name, count, controller=controller, ground=ground, **kwargs)

    noise = SensorModel(angle_noise=5e-3, rate_noise=5e-2, foot_noise=2e-3, delay=2e-3,
                        sample_period=1e-3, seed=noise_seed)
    out = [
        steady("nominal"),
        steady("body mass +20 %", mismatch=RobotMismatch.body(mass=1.2)),
        steady("body mass -20 %", mismatch=RobotMismatch.body(mass=0.8)),
        steady("link masses +10 %", mismatch=RobotMismatch.all_links(1.1)),
        steady("link masses -10 %", mismatch=RobotMismatch.all_links(0.9)),
        steady("body COM +1 cm along", mismatch=RobotMismatch.body(com=(0.01, 0.0))),
        steady("body COM -1 cm along", mismatch=RobotMismatch.body(com=(-0.01, 0.0))),
        steady("body COM +1 cm across", mismatch=RobotMismatch.body(com=(0.0, 0.01))),
        steady("body COM -1 cm across", mismatch=RobotMismatch.body(com=(0.0, -0.01))),
        steady("ground k 3e4", ground=GroundParameters.critically_damped(3e4)),
        steady("ground k 1e5", ground=GroundParameters.critically_damped(1e5)),
        steady("ground k 1e7", ground=GroundParameters.critically_damped(1e7)),
        steady("friction 0.3", ground=GroundParameters.critically_damped(1e6, friction=0.3)),
        steady("k 3e4 and friction 0.3",
               ground=GroundParameters.critically_damped(3e4, friction=0.3)),
        # a controller with the touch-down filter is told the delay (sensor_delay)
        steady("noise + 2 ms delay", sensors=noise, controller=dataclasses.replace(
            settings, sensor_delay=noise.delay if settings.touchdown_filter else 0.0)),
        steady("unknown +-2 cm steps every 3 hops", surprise=TerrainSurprise()),
    ]
    for phase, size, fractions in (("flight", 6.0, (0.05, 0.1, 0.3, 0.5, 0.7, 0.9, 0.95)),
                                   ("stance", 3.0, (0.1, 0.5, 0.9))):
        for sign in (1.0, -1.0):
            for fraction in fractions:
                push = Push(impulse=(sign * size, 0.0), phase=phase, hop=PUSH_HOP,
                            fraction=fraction)
                out.append(steady(f"push {sign * size:+.0f} N s {phase} {100 * fraction:.0f} %",
                                  PUSH_RUN, pushes=(push,)))
    return out


def capture_map(settings: ControllerSettings, phases: list[tuple[str, float]],
                sizes: list[float], robot: object,
                hops: list[list[int | None]] | None = None) -> list[list[bool]]:
    """Recovered (within 5 mm within 3 hops) for each size (rows) and phase (columns).

    ``hops``, if given, gets each cell's hops to recover (None: not recovered), row by row.
    """
    grid = []
    for size in sizes:
        row = []
        if hops is not None:
            hops.append([])
        for phase, fraction in phases:
            push = Push(impulse=(size, 0.0), phase=phase, hop=PUSH_HOP, fraction=fraction)
            result = run_scenario(Scenario.steady("map", PUSH_RUN, controller=settings,
                                                  pushes=(push,)), robot, progress=False)
            row.append(result.recovered())
            if hops is not None:
                hops[-1].append(result.hops_to_recover() if row[-1] else None)
        grid.append(row)
    return grid


def watch_cost(robot: object, hops: int) -> None:
    """Wall time of the unpushed run with the flight watch, over the default controller's.

    The watch's schedules expire every ``check_period``, each expiry a call back from the
    compiled backend into Python and a measurement of the COG momentum; the runs are
    side by side in this process (the machine's load moves both).
    """
    from pinhop.control.recovery import RecoverySettings

    def wall(settings: ControllerSettings) -> float:
        start = time.perf_counter()
        run_scenario(Scenario.steady("cost", hops, controller=settings), robot, progress=False)
        return time.perf_counter() - start

    base = min(wall(ControllerSettings()) for _ in range(2))
    print(f"watch cost, {hops} unpushed hops: default {base:.2f} s", flush=True)
    for period in (1e-3, 2e-3, 5e-3):
        settings = dataclasses.replace(ControllerSettings(), replan_flight=True,
                                       recovery=RecoverySettings(check_period=period))
        seconds = min(wall(settings) for _ in range(2))
        print(f"  check every {1e3 * period:.0f} ms: {seconds:.2f} s ({seconds / base:.2f}x)",
              flush=True)


def plot_maps(maps: dict[str, list[list[bool]]], phases: list[tuple[str, float]],
              sizes: list[float], path: Path) -> None:
    """The capture maps side by side (green: recovered)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    x = [f if p == "flight" else 1.0 + f for p, f in phases]
    fig, axes = plt.subplots(1, len(maps), figsize=(5.5 * len(maps), 4.6), squeeze=False)
    for ax, (name, grid) in zip(axes[0], maps.items(), strict=True):
        values = np.array(grid, dtype=float)
        xs, ys = np.meshgrid(x, sizes)
        ok = values > 0.5
        ax.scatter(xs[ok], ys[ok], marker="s", s=90, c="tab:green", label="recovered")
        ax.scatter(xs[~ok], ys[~ok], marker="x", s=60, c="tab:red", label="not recovered")
        ax.axvline(1.0, color="0.5", lw=0.8)
        # issue 13's acceptance range: +-6 N s in the flight, +-3 N s in the stance
        ax.fill_between([0.0, 1.0], -6.5, 6.5, color="0.85", zorder=0, lw=0)
        ax.fill_between([1.0, 2.0], -3.5, 3.5, color="0.85", zorder=0, lw=0,
                        label="acceptance range")
        ax.set_xlabel("impulse phase: flight 0-1, stance 1-2 [-]")
        ax.set_ylabel("horizontal impulse on the body over 10 ms [N s]")
        ax.set_title(f"capture map, {name} ({ok.sum()}/{ok.size} recovered)")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Run the grid and the capture maps; print the table and the JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--hops", type=int, default=200, help="hops of each run (default 200)")
    parser.add_argument("--quick", action="store_true", help="40 hops and a coarse map")
    parser.add_argument("--controller",
                        choices=(*controllers(), "all"),
                        default="all", help="one controller, or all of them")
    parser.add_argument("--only", default=None,
                        help="run only the scenarios whose name contains this text")
    parser.add_argument("--noise-seed", type=int, default=1, help="seed of the noise row")
    parser.add_argument("--no-map", action="store_true", help="skip the capture map")
    parser.add_argument("--map-phase", choices=("both", "flight", "stance"), default="both",
                        help="the map's phases (default both)")
    parser.add_argument("--map-step", type=float, default=None,
                        help="the map's phase step (default 0.1, 0.25 with --quick)")
    parser.add_argument("--map-sizes", default=None,
                        help="the map's impulses [N s], comma-separated (default +-2 to +-8)")
    parser.add_argument("--out", type=Path, default=Path("out/robustness"),
                        help="folder of capture_map.png")
    args = parser.parse_args(argv)
    hops = 40 if args.quick else args.hops
    robot = load_robot()
    available = controllers()
    names = list(available) if args.controller == "all" else [args.controller]
    if any(name not in available for name in names):
        print(f"controller {names} not available (have {list(available)})", file=sys.stderr)
        return 2
    rows = []
    header = (f"{'scenario':36s} {'controller':9s} {'done':>5s} {'mean [mm]':>10s} "
              f"{'worst [mm]':>11s} {'recover':>8s} {'wall [s]':>8s}  failure")
    print(header)
    for scenario_index, named in enumerate(scenarios(ControllerSettings(), hops,
                                                     args.noise_seed)):
        if args.only is not None and args.only not in named.name:
            continue
        for name in names:
            scenario = scenarios(available[name], hops, args.noise_seed)[scenario_index]
            start = time.perf_counter()
            result = run_scenario(scenario, robot, progress=False)
            wall = time.perf_counter() - start
            row = result.row()
            row["controller"] = name
            rows.append(row)
            failure = result.experiment.simulation.failure
            recover = row["hops_to_recover"]
            mean = row["mean_error_mm"]
            worst = row["worst_error_mm"]
            print(f"{scenario.name:36s} {name:9s} {str(row['completed']):>5s} "
                  f"{mean if mean is not None else float('nan'):10.3f} "
                  f"{worst if worst is not None else float('nan'):11.3f} "
                  f"{'-' if recover is None else recover:>8} {wall:8.1f}  "
                  f"{'' if failure is None else failure.reason[:70]}", flush=True)
    if "recovery" in names or "combined" in names:
        watch_cost(robot, hops)
    if not args.no_map:
        step = args.map_step or (0.25 if args.quick else 0.1)
        fractions = [round(step / 2 + step * i, 3) for i in range(int(round(1 / step)))]
        phases = [(p, f) for p in ("flight", "stance") if args.map_phase in (p, "both")
                  for f in fractions]
        sizes = [-6.0, -3.0, 3.0, 6.0] if args.quick else [-8.0, -6.0, -4.0, -3.0, -2.0, 2.0,
                                                            3.0, 4.0, 6.0, 8.0]
        if args.map_sizes:
            sizes = [float(x) for x in args.map_sizes.split(",")]
        maps = {}
        for name in names:
            start = time.perf_counter()
            hops_map: list[list[int | None]] = []
            maps[name] = capture_map(available[name], phases, sizes, robot, hops_map)
            recovered = sum(sum(r) for r in maps[name])
            print(f"capture map {name}: {recovered}/{len(sizes) * len(phases)} recovered "
                  f"({time.perf_counter() - start:.0f} s); a recovered cell shows its hops",
                  flush=True)
            for size, row in zip(sizes, hops_map, strict=True):
                print(f"  {size:+5.1f} N s  " + "".join("." if n is None else str(n)
                                                        for n in row))
        path = args.out / "capture_map.png"
        plot_maps(maps, phases, sizes, path)
        print(f"capture map figure: {path}")
    print(json.dumps({"scenarios": rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
