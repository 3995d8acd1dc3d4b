"""``pinhop run steady|transition``: the paper's experiments, closed loop, with outputs."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path

from pinhop.control.hopping import ControllerSettings, TrackingGains
from pinhop.errors import ConfigurationError, SimulationError
from pinhop.experiments import scenario as scenarios
from pinhop.experiments.outputs import write_outputs
from pinhop.experiments.paper import ExperimentConfig, run_experiment, steady_state, transition
from pinhop.sim.ground import GroundParameters

_EXPERIMENTS: dict[str, Callable[..., ExperimentConfig]] = {
    "steady": steady_state,
    "transition": transition,
}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``run`` sub-command."""
    parser = subparsers.add_parser(
        "run",
        help="run one of the paper's experiments (section 4) closed loop",
        description="Run section 4.1 (steady) or 4.2 (transition) on the compliant ground and "
        "write log.npz, summary.json, figures/ and playback.html into --out.",
    )
    parser.add_argument("experiment", choices=sorted(_EXPERIMENTS), help="which experiment")
    parser.add_argument("--out", required=True, type=Path, help="output folder (created)")
    parser.add_argument("--hops", type=int, default=20, help="number of flights (default 20)")
    parser.add_argument(
        "--pure-pd", action="store_true", help="PD tracking only, no inverse-dynamics feed-forward"
    )
    parser.add_argument(
        "--gain-scale", type=float, default=1.0, help="multiply every PD gain (default 1)"
    )
    parser.add_argument("--stiffness", type=float, default=None, help="ground stiffness [N/m]")
    parser.add_argument("--friction", type=float, default=None, help="ground friction [-]")
    parser.add_argument("--dt-flight", type=float, default=None, help="flight step [s]")
    parser.add_argument("--dt-stance", type=float, default=None, help="stance step [s]")
    parser.add_argument(
        "--no-viz", action="store_true", help="write only log.npz and summary.json"
    )
    parser.add_argument(
        "--backend", choices=("auto", "native", "python"), default="auto",
        help="simulation backend (default auto: the compiled one when built)",
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    scenarios.add_arguments(parser)
    parser.set_defaults(func=run)


def _config(args: argparse.Namespace) -> ExperimentConfig:
    if args.hops < 1:
        raise ConfigurationError(f"--hops must be at least 1, got {args.hops}")
    if not (math.isfinite(args.gain_scale) and args.gain_scale > 0):
        raise ConfigurationError(f"--gain-scale must be positive, got {args.gain_scale}")
    if args.pure_pd:
        gains = TrackingGains.pure_pd(args.gain_scale)
    else:
        gains = TrackingGains().scaled(args.gain_scale)
    kwargs: dict = {"controller": ControllerSettings(gains=gains)}
    ground = GroundParameters()
    if args.stiffness is not None:
        ground = GroundParameters.critically_damped(args.stiffness)
    if args.friction is not None:
        ground = dataclasses.replace(ground, friction=args.friction)
        kwargs["friction"] = args.friction  # the margins are measured against it too
    kwargs["ground"] = ground
    if args.dt_flight is not None:
        kwargs["dt_flight"] = args.dt_flight
    if args.dt_stance is not None:
        kwargs["dt_stance"] = args.dt_stance
    return _EXPERIMENTS[args.experiment](args.hops, **kwargs)


def run(args: argparse.Namespace) -> int:
    """Run the experiment, write the outputs, print the per-hop table and where they are."""
    config = _config(args)
    try:  # before the run, so that a bad folder costs no simulation
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigurationError(f"--out {args.out}: cannot create the folder: {exc}") from exc
    scenario = scenarios.scenario_from_args(args, config)
    if scenario is not None:
        result = scenarios.run_scenario(
            scenario, progress=False if args.quiet else None, backend=args.backend
        ).experiment
    else:
        result = run_experiment(
            config, progress=False if args.quiet else None, backend=args.backend
        )
    try:
        written = write_outputs(result, args.out, plugins=not args.no_viz)
    except OSError as exc:
        raise SimulationError(
            f"the run finished but writing into {args.out} failed: {exc}"
        ) from exc
    if args.json:
        print(json.dumps(result.summary(), allow_nan=False))
    else:
        print(result.table())
        sim = result.simulation
        print(
            f"\n{config.name}: {len(result.hops)} hops, {sim.simulated_time:.2f} s simulated in "
            f"{sim.wall_time:.2f} s ({sim.realtime_factor:.1f}x real time)"
        )
        print(f"outputs in {args.out.resolve()}:")
        for paths in written.values():
            for path in paths:
                if path.parent.name == "figures" and path.suffix == ".svg":
                    continue
                print(f"  {path}")
    return 0 if result.ok else 1
