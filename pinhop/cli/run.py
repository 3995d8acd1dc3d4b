"""``pinhop run steady|transition``: the paper's experiments, closed loop, with outputs.

Every flag is checked before the simulation starts (ranges in ``--help``), and so is the
output folder (created, writable). The run's wall time is estimated from the hop count and
the steps; above ``--max-wall-time`` the run is refused.

The log streams to ``--out/log.npz`` in chunks (memory bounded for any number of hops; the
figures and playback see at most ~200,000 rows: every k-th step of a longer run, k in
``summary.json``). SIGINT (Ctrl-C) or SIGTERM stops the run at its next step: the log and
summary of what was simulated (``completed: false``, ``stopped``) and the outputs that fit
are written, and the command exits with 128 + the signal number and one line. A second
signal, or one while the outputs are written, abandons the output being written (no
temporary file is left) and still writes ``summary.json`` last, listing the outputs that
exist.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Callable
from pathlib import Path

from pinhop.atomic import remove_leftovers
from pinhop.cli import course as course_cli
from pinhop.cli.report import print_outputs
from pinhop.cli.signals import SignalGuard
from pinhop.control.hopping import ControllerSettings, TrackingGains
from pinhop.errors import ConfigurationError, SimulationError
from pinhop.experiments import scenario as scenarios
from pinhop.experiments.outputs import write_outputs
from pinhop.experiments.paper import (
    DEFAULT_MEMORY_ROWS,
    ExperimentConfig,
    run_experiment,
    steady_state_config,
    transition_config,
)
from pinhop.sim.ground import GroundParameters
from pinhop.validation import cli_number, writable_folder

_EXPERIMENTS: dict[str, Callable[..., ExperimentConfig]] = {
    "steady": steady_state_config,
    "transition": transition_config,
}

#: Ranges of the flags (what the simulator and controller are meant for).
MAX_HOPS = 100_000
GAIN_SCALE = (0.0, 100.0)
STIFFNESS = (1e3, 1e9)  # N/m
FRICTION = (0.0, 5.0)
DT = (1e-6, 1e-2)  # s
#: Default limit of the estimated wall time [s] (``--max-wall-time``).
MAX_WALL_TIME = 1800.0

#: The wall-time model of the estimate: per integrator step [s] on each backend and per
#: hop (the controller's planning) [s]; measured on one core with a margin of ~2x.
_STEP_COST = {"native": 4e-6, "python": 8e-5}
_HOP_COST = 6e-3


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``run`` sub-command."""
    parser = subparsers.add_parser(
        "run",
        help="run one of the paper's experiments (section 4) closed loop",
        description="Run section 4.1 (steady) or 4.2 (transition) on the compliant ground and "
        "write log.npz, figures/, playback.html and (last) summary.json into --out. "
        "Ctrl-C or SIGTERM stops the run and keeps what was simulated (see the README).",
    )
    parser.add_argument(
        "experiment", choices=[*sorted(_EXPERIMENTS), "course"], help="which experiment"
    )
    course_cli.add_arguments(parser)  # course FILE.toml [--controller]
    parser.add_argument("--out", required=True, help="output folder (created if missing)")
    parser.add_argument(
        "--hops", type=cli_number(1, MAX_HOPS, integer=True), default=20,
        help=f"number of flights, 1 to {MAX_HOPS} (2 or more for transition; default 20)",
    )
    parser.add_argument(
        "--pure-pd", action="store_true", help="PD tracking only, no inverse-dynamics feed-forward"
    )
    parser.add_argument(
        "--gain-scale", type=cli_number(*GAIN_SCALE, low_open=True), default=1.0,
        help=f"multiply every PD gain, in ({GAIN_SCALE[0]:g}, {GAIN_SCALE[1]:g}] (default 1)",
    )
    parser.add_argument(
        "--stiffness", type=cli_number(*STIFFNESS), default=None,
        help=f"ground stiffness [N/m], {STIFFNESS[0]:g} to {STIFFNESS[1]:g} (default 1e6), "
        "critically damped",
    )
    parser.add_argument(
        "--friction", type=cli_number(*FRICTION, low_open=True), default=None,
        help=f"ground friction coefficient, in ({FRICTION[0]:g}, {FRICTION[1]:g}] (default 0.8)",
    )
    parser.add_argument(
        "--dt-flight", type=cli_number(*DT), default=None,
        help=f"flight step [s], {DT[0]:g} to {DT[1]:g} (default 5e-4)",
    )
    parser.add_argument(
        "--dt-stance", type=cli_number(*DT), default=None,
        help=f"stance step [s], {DT[0]:g} to {DT[1]:g} (default 2.5e-4)",
    )
    parser.add_argument(
        "--max-wall-time", type=cli_number(0.0), default=MAX_WALL_TIME, metavar="S",
        help=f"refuse a run whose estimated wall time exceeds S seconds (default "
        f"{MAX_WALL_TIME:g}; 0: no limit)",
    )
    parser.add_argument(
        "--log-every", type=cli_number(1, 10_000, integer=True), default=1, metavar="K",
        help="write every K-th step to log.npz, 1 to 10000 (default 1: every step; the hops "
        "are measured on every step)",
    )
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
    if args.experiment == "transition" and args.hops < 2:
        raise ConfigurationError(f"--hops must be at least 2 for transition, got {args.hops}")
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


def estimate_wall_time(config: ExperimentConfig, backend: str) -> float:
    """A pessimistic estimate of a run's wall time [s] (flight and stance half the time each).

    Args:
        config: The experiment.
        backend: "python", or "native"/"auto" (the compiled loop).
    """
    simulated = sum(h.objective.step_length / h.objective.velocity for h in config.hops)
    steps = simulated * (0.5 / config.dt_flight + 0.5 / config.dt_stance)
    cost = _STEP_COST["python" if backend == "python" else "native"]
    return steps * cost + len(config.hops) * _HOP_COST


def _output_folder(text: str) -> Path:
    """The checked ``--out`` folder: named, a folder (created), writable."""
    if not text.strip():
        raise ConfigurationError("--out must name a folder, got an empty string")
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise ConfigurationError(f"--out {out}: exists and is not a folder")
    writable_folder(out, f"--out {out}", create=True)
    return out


def run(args: argparse.Namespace) -> int:
    """Run the experiment, write the outputs, print the per-hop table and where they are."""
    if args.experiment == "course":
        return course_cli.run(args)
    config = _config(args)
    estimate = estimate_wall_time(config, args.backend)
    if args.max_wall_time and estimate > args.max_wall_time:
        raise ConfigurationError(
            f"the run would take about {estimate:.0f} s of wall time (estimate), more than "
            f"--max-wall-time {args.max_wall_time:g} s; raise it (0: no limit) or ask for less"
        )
    out = _output_folder(args.out)  # before the run, so that a bad folder costs no simulation
    remove_leftovers(out)  # temporary files of an earlier run that was killed
    try:
        with SignalGuard() as guard:
            return _run(args, config, out, guard)
    finally:
        remove_leftovers(out, own=True)


def _run(args: argparse.Namespace, config: ExperimentConfig, out: Path,
         guard: SignalGuard) -> int:
    scenario = scenarios.scenario_from_args(args, config)
    try:
        if scenario is not None:  # pushes, sensors, a mismatch, surprise steps (issue 13)
            result = scenarios.run_scenario(
                scenario, progress=False if args.quiet else None, backend=args.backend
            ).experiment
        else:
            result = run_experiment(
                config, progress=False if args.quiet else None, backend=args.backend,
                interrupt=guard.reason, log_path=out / "log.npz", log_every=args.log_every,
                memory_rows=0 if args.no_viz else DEFAULT_MEMORY_ROWS,  # rows for the figures
            )
    except KeyboardInterrupt:
        print(f"pinhop run: interrupted twice ({guard.reason()}) before the run could stop; "
              f"nothing written", file=sys.stderr)
        return guard.exit_code
    try:
        written = write_outputs(result, out, plugins=not args.no_viz, on_phase=guard.phase)
    except KeyboardInterrupt:
        print(f"pinhop run: interrupted ({guard.reason()}) while writing the outputs; "
              f"summary.json lists what exists in {out.resolve()} (completed: false)",
              file=sys.stderr)
        return guard.exit_code
    except OSError as exc:
        raise SimulationError(
            f"the run finished but writing into {out} failed: {exc}"
        ) from exc
    if result.stopped is not None:
        print(f"pinhop run: stopped by {result.stopped} after {len(result.hops)} of "
              f"{len(config.hops)} hops ({result.simulation.simulated_time:.2f} s simulated); "
              f"log, summary (completed: false) and outputs in {out.resolve()}",
              file=sys.stderr)
        return guard.exit_code
    if args.json:
        print(json.dumps(json.loads((out / "summary.json").read_text(encoding="utf-8"))))
    else:
        print(result.table(limit=40))
        sim = result.simulation
        print(
            f"\n{config.name}: {len(result.hops)} hops, {sim.simulated_time:.2f} s simulated in "
            f"{sim.wall_time:.2f} s ({sim.realtime_factor:.1f}x real time)"
        )
        if result.after_end:
            print(f"after the last touch-down (not a failure): {result.after_end}")
        print_outputs(written, out)
    return 0 if result.ok else 1
