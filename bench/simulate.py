"""Speed of the closed loop: pinhop's simulator against a naive fixed-step baseline.

Runs a controller for N hops (default 20: take-off to the 20th touch-down) on the default
ground with

1. the default simulator (linearly implicit steps at the default dt, contact events
   located; the compiled physics step, the controller handing over schedules),
2. the same controller called at every step instead (no schedules: the cost of a Python
   controller call and of the binding per step),
3. the default at half the steps (convergence: how far the footfalls, step lengths and
   flight apexes move),
4. the naive baseline: fixed-step semi-implicit Euler at dt = 1e-4 s with explicit PD and
   ground forces, the same controller,

and prints the real-time factors (simulated seconds per wall second, best of ``--repeat``
runs), then one JSON object on its last line with at least ``realtime_factor``,
``baseline_realtime_factor`` and ``peak_rss_mb``.

``--against DIR`` also times the default run and the baseline of another checkout (e.g.
an older commit: ``git worktree add /tmp/old d2ceb7f`` with its library built by
``PYTHONPATH=/tmp/old python -m pinhop.sim.native.build``) side by side with this one:
both in fresh subprocesses, alternating, best of ``--repeat`` each, and prints the wall
time ratios old / new (> 1: this checkout is faster). The section 4.1 controller only.

Controllers (:data:`CONTROLLER_FACTORIES`, ``--controller``): ``steady`` (default) is the
section 4.1 run of :class:`pinhop.control.hopping.HoppingController`; ``hop-in-place`` is a
bench-only test controller of this file (PD tracking of a leg-length trajectory, hopping in
place at the section 4.1 timing) that needs nothing but the simulator. Another controller
plugs in as a factory ``(robot, hops) -> (controller, q0, v0)``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from pinhop.control.interface import (
    CommandSchedule,
    Controller,
    JointCommand,
    Observation,
    joint_positions,
)
from pinhop.model.analytic import cog_offset, momentum_coefficients
from pinhop.model.coordinates import paper_to_q, paper_to_v
from pinhop.model.robot import Robot, RobotParameters, load_robot
from pinhop.planning.polynomials import BoundaryState, QuinticPolynomial
from pinhop.sim.log import TOUCHDOWN, LogRecorder, SimulationLog
from pinhop.sim.simulator import (
    BASELINE_DT,
    DEFAULT_DT_FLIGHT,
    DEFAULT_DT_STANCE,
    SimulationResult,
    Simulator,
    event_driven,
)


@dataclass
class HopInPlaceController:
    """Bench-only test controller: hops in place with the COG above the foot.

    The leg length is the COG height above the ankle, ``h``; every posture keeps the COG
    ``cog_ahead`` in front of the ankle with the body upright (a table of postures by
    ``h``). Flight: the COG follows its parabola and the foot a bump of height
    ``foot_apex``, so the foot leaves and meets the ground at zero velocity. Stance: ``h``
    follows a quintic from its touch-down state to the take-off state (``h`` nominal,
    rising at ``take_off_speed``). PD tracking only, ankle torque truncated to keep the ZMP
    in the foot. It hops at the section 4.1 timing (0.2 s flight, 0.2 s stance).
    """

    robot: Robot
    kp: tuple[float, float, float] = (3000.0, 3000.0, 3000.0)
    kd: tuple[float, float, float] = (100.0, 100.0, 100.0)
    stance_time: float = 0.2
    take_off_speed: float = 0.981
    foot_apex: float = 0.05
    landing_speed: float = 0.2
    cog_ahead: float = 0.03
    nominal_knee: float = math.radians(42.0)
    balance_gains: tuple[float, float] = (2.0, 0.5)
    _table: tuple[np.ndarray, ...] = field(init=False, repr=False)
    _plan: QuinticPolynomial | None = field(init=False, default=None, repr=False)
    _t_td: float = field(init=False, default=0.0)
    _t_to: float | None = field(init=False, default=None)
    _take_off_rate: float = field(init=False, default=0.0)
    _offset: np.ndarray = field(init=False, default_factory=lambda: np.zeros(3))
    _data: pin.Data = field(init=False, repr=False)

    def __post_init__(self) -> None:
        params = self.robot.params
        self._data = self.robot.model.createData()
        knees, hips, bodies = self._zero_momentum_family(params)
        heights = np.array(
            [cog_offset(params, k, h, b)[1] for k, h, b in zip(knees, hips, bodies, strict=True)]
        )
        order = np.argsort(heights)
        y = heights[order]
        columns = [knees[order], hips[order], bodies[order]]
        self._table = (y, *columns, *(np.gradient(c, y) for c in columns))
        self.nominal_height = float(np.interp(self.nominal_knee, knees, heights))
        self.flight_time = 2.0 * self.take_off_speed / params.gravity

    def _zero_momentum_family(
        self, params: RobotParameters
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Postures by knee angle with the COG ``cog_ahead`` in front of the ankle along which
        the angular momentum about the COG stays zero (mu_G = A3 th3' - A23 th23' - A12 th12',
        ERRATA 1): moving along it needs no moment about the COG, in flight or in stance."""

        def ahead(knee: float, hip: float, body: float) -> float:
            return float(cog_offset(params, knee, hip, body)[0]) - self.cog_ahead

        def slope(knee: float, state: np.ndarray) -> np.ndarray:
            hip, body = float(state[0]), float(state[1])
            eps = 1e-7
            dk = (ahead(knee + eps, hip, body) - ahead(knee - eps, hip, body)) / (2 * eps)
            dh = (ahead(knee, hip + eps, body) - ahead(knee, hip - eps, body)) / (2 * eps)
            db = (ahead(knee, hip, body + eps) - ahead(knee, hip, body - eps)) / (2 * eps)
            a3, a23, a12 = momentum_coefficients(params, knee, hip)
            # body' = (a23 hip' + a12) / a3 and dk + dh hip' + db body' = 0
            hip_rate = -(dk + db * a12 / a3) / (dh + db * a23 / a3)
            return np.array([hip_rate, (a23 * hip_rate + a12) / a3])

        body0 = 0.5 * math.pi
        hip0 = brentq(lambda h: ahead(self.nominal_knee, h, body0), -2.5, 1.5)
        parts = []
        for end in (math.radians(10.0), math.radians(100.0)):
            grid = np.linspace(self.nominal_knee, end, 200)
            sol = solve_ivp(
                slope, (grid[0], grid[-1]), [hip0, body0], t_eval=grid, rtol=1e-10, atol=1e-12
            )
            parts.append((grid, sol.y))
        (k0, y0), (k1, y1) = parts
        knees = np.concatenate([k0[::-1], k1[1:]])
        hips = np.concatenate([y0[0][::-1], y1[0][1:]])
        bodies = np.concatenate([y0[1][::-1], y1[1][1:]])
        return knees, hips, bodies

    def posture(self, height: float, rate: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Joint references (theta1, theta12, theta23) and rates for a leg length ``h`` [m]."""
        y, knee_y, hip_y, body_y, dknee, dhip, dbody = self._table
        knee = float(np.interp(height, y, knee_y))
        hip = float(np.interp(height, y, hip_y))
        body = float(np.interp(height, y, body_y))
        knee_rate = float(np.interp(height, y, dknee)) * rate
        hip_rate = float(np.interp(height, y, dhip)) * rate
        body_rate = float(np.interp(height, y, dbody)) * rate
        q_ref = np.array([body - knee - hip, knee, hip])
        v_ref = np.array([body_rate - knee_rate - hip_rate, knee_rate, hip_rate])
        return q_ref, v_ref

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Just after a take-off: nominal posture, COG rising, foot at rest 1 um up."""
        q_ref, v_ref = self.posture(self.nominal_height, self.take_off_speed)
        body = float(q_ref.sum())
        q0 = paper_to_q(q_ref[1], q_ref[2], body, 0.0, 1e-6)
        v0 = paper_to_v(q0, 0.0, 0.0, v_ref[1], v_ref[2], float(v_ref.sum()))
        return q0, v0

    def reset(self, observation: Observation) -> None:
        """Forget the phase plans."""
        self._plan = None
        self._t_to = None

    def _flight_leg(self, t: float) -> tuple[float, float]:
        """Leg length and rate ``t`` after take-off: the COG's parabola minus a foot bump,
        then (if the ground is not there yet) the foot descending at 0.3 m/s."""
        v, g = self._take_off_rate, self.robot.params.gravity
        period = max(2.0 * v / g, 0.05)
        cog = v * t - 0.5 * g * t * t
        if t >= period:
            late = t - period
            return self.nominal_height + cog + 0.3 * late, v - g * t + 0.3
        s = t / period
        # Foot height: a bump of height ~foot_apex leaving the ground smoothly and landing
        # at landing_speed (a non-tangential touch-down keeps its time well conditioned).
        apex, landing = 64.0 * self.foot_apex, self.landing_speed * period
        bump = apex * (s * (1.0 - s)) ** 3 + landing * s**3 * (1.0 - s)
        bump_rate = (
            apex * 3.0 * (s * (1.0 - s)) ** 2 * (1.0 - 2.0 * s)
            + landing * (3.0 * s**2 - 4.0 * s**3)
        ) / period
        return self.nominal_height + cog - bump, v - g * t - bump_rate

    def command(self, observation: Observation) -> JointCommand:
        """PD references of the current phase."""
        contact = observation.contact
        if not contact.in_contact:
            self._plan = None
            if self._t_to is None:
                self._t_to = observation.time
                pin.centerOfMass(self.robot.model, self._data, observation.q, observation.v)
                self._take_off_rate = float(self._data.vcom[0][1])
            height, rate = self._flight_leg(observation.time - self._t_to)
            q_ref, v_ref = self.posture(height, rate)
            return JointCommand(q_ref=q_ref, v_ref=v_ref, kp=self.kp, kd=self.kd)
        self._t_to = None
        if self._plan is None:
            pin.centerOfMass(self.robot.model, self._data, observation.q, observation.v)
            height = float(self._data.com[0][1] - contact.foot[1])
            c, s = float(observation.q[2]), float(observation.q[3])
            foot_vy = s * float(observation.v[0]) + c * float(observation.v[1])
            rate = float(self._data.vcom[0][1]) - foot_vy
            g = self.robot.params.gravity
            self._plan = QuinticPolynomial.from_boundary(
                BoundaryState(height, rate, -g),
                BoundaryState(self.nominal_height, self.take_off_speed, -g),
                self.stance_time,
            )
            self._t_td = observation.time
            q_family, _ = self.posture(height)
            self._offset = joint_positions(observation.q) - q_family
        s = min(observation.time - self._t_td, self.stance_time)
        height = float(self._plan.evaluate(s))
        rate = float(self._plan.evaluate(s, 1))
        q_ref, v_ref = self.posture(height, rate)
        # Start from the measured posture and blend into the family by mid-stance.
        u = min(2.0 * s / self.stance_time, 1.0)
        fade = 1.0 - u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
        fade_rate = -30.0 * u * u * (1.0 - u) ** 2 * 2.0 / self.stance_time
        q_ref = q_ref + fade * self._offset
        v_ref = v_ref + fade_rate * self._offset
        # Balance: lean the leg back when the COG is ahead of its place or moving forward.
        pin.centerOfMass(self.robot.model, self._data, observation.q, observation.v)
        ahead = float(self._data.com[0][0] - contact.foot[0]) - self.cog_ahead
        q_ref[0] += self.balance_gains[0] * ahead + self.balance_gains[1] * float(
            self._data.vcom[0][0]
        )
        r_y = max(float(contact.force[1]), 0.0)
        params = self.robot.params
        bounds = (-params.heel_length * r_y, params.toe_length * r_y)
        return JointCommand(
            q_ref=q_ref, v_ref=v_ref, kp=self.kp, kd=self.kd, ankle_torque_bounds=bounds
        )


def hop_in_place(robot: Robot, hops: int) -> tuple[Controller, np.ndarray, np.ndarray]:
    """The bench test controller and its initial state (just after a take-off)."""
    controller = HopInPlaceController(robot)
    q0, v0 = controller.initial_state()
    return controller, q0, v0


def steady(robot: Robot, hops: int) -> tuple[Controller, np.ndarray, np.ndarray]:
    """The section 4.1 run: the hopping controller from its first planned take-off."""
    from pinhop.control.hopping import HoppingController
    from pinhop.experiments.paper import steady_state_config

    config = steady_state_config(hops=hops)
    controller = HoppingController(robot, list(config.hops), config.controller)
    q0, v0 = controller.initial_state()
    return controller, q0, v0


Factory = Callable[[Robot, int], tuple[Controller, np.ndarray, np.ndarray]]
#: name -> factory ``(robot, hops) -> (controller, q0, v0)``, the state at a take-off.
CONTROLLER_FACTORIES: dict[str, Factory] = {"steady": steady, "hop-in-place": hop_in_place}


class TimedController:
    """A controller proxy that adds up the wall time spent in ``command``."""

    def __init__(self, inner: Controller) -> None:
        self.inner = inner
        self.seconds = 0.0
        self.calls = 0

    def reset(self, observation: Observation) -> None:
        self.inner.reset(observation)

    def command(self, observation: Observation) -> JointCommand:
        start = time.perf_counter()
        command = self.inner.command(observation)
        self.seconds += time.perf_counter() - start
        self.calls += 1
        return command


class TimedScheduledController(TimedController):
    """The proxy of a controller that also hands over schedules (the native backend's)."""

    def schedule(self, observation: Observation) -> CommandSchedule:
        start = time.perf_counter()
        schedule = self.inner.schedule(observation)  # type: ignore[attr-defined]
        self.seconds += time.perf_counter() - start
        self.calls += 1
        return schedule


class TimedRecorder(LogRecorder):
    """A log recorder that measures the wall time of :meth:`finish` (the log's COG rows)."""

    seconds = 0.0

    def finish(self, *args: object, **kwargs: object) -> SimulationLog:
        start = time.perf_counter()
        log = super().finish(*args, **kwargs)  # type: ignore[arg-type]
        self.seconds = time.perf_counter() - start
        return log


#: Controller wall time of each result, by id (filled by :func:`run`).
CONTROLLER_SECONDS: dict[int, tuple[float, int]] = {}
#: Wall time of the log's finish of each result [s], by id (filled by :func:`run`).
FINISH_SECONDS: dict[int, float] = {}


def run(
    robot: Robot, factory: str, hops: int, duration: float, schedules: bool = True,
    **simulator_options: object,
) -> SimulationResult:
    """Run a registered controller from a take-off up to its ``hops``-th touch-down.

    ``schedules=False`` hides the controller's schedules: it is called at every step.
    """
    controller, q0, v0 = CONTROLLER_FACTORIES[factory](robot, hops)
    scheduled = schedules and callable(getattr(controller, "schedule", None))
    timed = (TimedScheduledController if scheduled else TimedController)(controller)
    simulator = Simulator(robot, progress=False, **simulator_options)  # type: ignore[arg-type]

    seen = [0, 0]  # events counted so far, touch-downs among them

    @event_driven
    def stop(observation: Observation, events: object) -> bool:
        # counts the new events only (so the native backend may poll it at events)
        if len(events) != seen[0]:  # type: ignore[arg-type]
            new = events[seen[0]:]  # type: ignore[index]
            seen[1] += sum(1 for e in new if e.kind == TOUCHDOWN)
            seen[0] = len(events)  # type: ignore[arg-type]
        return seen[1] >= hops

    recorder = TimedRecorder()
    result = simulator.run(timed, q0, v0, duration, stop=stop, recorder=recorder)
    CONTROLLER_SECONDS[id(result)] = (timed.seconds, timed.calls)
    FINISH_SECONDS[id(result)] = recorder.seconds
    return result


def best_of(repeat: int, job: Callable[[], SimulationResult]) -> SimulationResult:
    """The fastest of ``repeat`` runs (the machine is shared: the minimum is the cost)."""
    results = [job() for _ in range(repeat)]
    return min(results, key=lambda r: r.wall_time)


def footfalls(result: SimulationResult) -> np.ndarray:
    """Touch-down foot positions (N, 2) [m]."""
    return np.array([e.foot for e in result.events if e.kind == TOUCHDOWN]).reshape(-1, 2)


def apexes(result: SimulationResult) -> np.ndarray:
    """Highest foot height of each flight [m]."""
    log = result.log
    flight = log.phase == 0
    edges = np.flatnonzero(np.diff(flight.astype(int)) != 0) + 1
    peaks = []
    for segment in np.split(np.arange(len(log)), edges):
        if segment.size and flight[segment[0]]:
            peaks.append(float(log.foot[segment, 1].max()))
    return np.array(peaks)


def compare(a: SimulationResult, b: SimulationResult) -> dict[str, float]:
    """Largest differences between two runs: footfalls, step lengths, flight apexes [m]."""
    fa, fb = footfalls(a), footfalls(b)
    n = min(len(fa), len(fb))
    m = min(len(apexes(a)), len(apexes(b)))
    if n < 2:
        return {"footfall_m": math.nan, "step_length_m": math.nan, "apex_m": math.nan}
    steps_a, steps_b = np.diff(fa[:n, 0]), np.diff(fb[:n, 0])
    return {
        "footfall_m": float(np.abs(fa[:n] - fb[:n]).max()),
        "step_length_m": float(np.abs(steps_a - steps_b).max()),
        "apex_m": float(np.abs(apexes(a)[:m] - apexes(b)[:m]).max()) if m else math.nan,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--controller", choices=sorted(CONTROLLER_FACTORIES), default="steady"
    )
    parser.add_argument("--hops", type=int, default=20)
    parser.add_argument("--repeat", type=int, default=3, help="runs per timing (best is kept)")
    parser.add_argument("--no-baseline", action="store_true", help="skip the slow baseline")
    parser.add_argument("--against", default=None,
                        help="a checkout to time side by side with this one (see the doc)")
    args = parser.parse_args(argv)

    robot = load_robot()
    duration = 0.5 * (args.hops + 2)
    name = args.controller
    fast = best_of(args.repeat, lambda: run(robot, name, args.hops, duration))
    backend = str(fast.log.meta["backend"])
    python = best_of(
        args.repeat, lambda: run(robot, name, args.hops, duration, schedules=False)
    )
    half = run(
        robot, name, args.hops, duration, dt_flight=DEFAULT_DT_FLIGHT / 2,
        dt_stance=DEFAULT_DT_STANCE / 2,
    )
    summary: dict[str, object] = {
        "controller": name,
        "hops": len(footfalls(fast)),
        "simulated_s": fast.simulated_time,
        "failure": str(fast.failure) if fast.failure else None,
        "steps": fast.steps,
        "wall_s": fast.wall_time,
        "realtime_factor": fast.realtime_factor,
        "controller_wall_s": CONTROLLER_SECONDS[id(fast)][0],
        "controller_calls": CONTROLLER_SECONDS[id(fast)][1],
        "simulator_us_per_step": 1e6
        * (fast.wall_time - CONTROLLER_SECONDS[id(fast)][0])
        / max(fast.steps, 1),
        "backend": backend,
        # where the simulator's share goes: the compiled loop, the log's finish (outside
        # wall_s), and the rest of the Python side (calls back, observations, sources)
        "native_loop_us_per_step": 1e6 * float(fast.log.meta.get("native_time", math.nan))
        / max(fast.steps, 1),
        "log_finish_ms": 1e3 * FINISH_SECONDS[id(fast)],
        "python_side_ms": 1e3 * (fast.wall_time - CONTROLLER_SECONDS[id(fast)][0]
                                 - float(fast.log.meta.get("native_time", math.nan))),
        "every_step_realtime_factor": python.realtime_factor,
        "every_step_wall_s": python.wall_time,
        "schedules_vs_every_step_speedup": python.wall_time / fast.wall_time,
        "schedules_vs_every_step": compare(fast, python),
        "half_step_change": compare(fast, half),
        "half_step_realtime_factor": half.realtime_factor,
    }
    print(f"controller {name}: {summary['hops']} hops, {fast.simulated_time:.3f} s simulated")
    print(
        f"implicit, {backend} backend (dt {DEFAULT_DT_FLIGHT:g} flight / "
        f"{DEFAULT_DT_STANCE:g} stance): {fast.steps} steps, "
        f"{fast.wall_time:.3f} s wall, {fast.realtime_factor:.1f}x real time "
        f"(controller {summary['controller_wall_s']:.3f} s in {summary['controller_calls']} "
        f"calls, simulator {summary['simulator_us_per_step']:.1f} us per step: compiled loop "
        f"{summary['native_loop_us_per_step']:.2f} us per step, Python side "
        f"{summary['python_side_ms']:.1f} ms; then the log's finish "
        f"{summary['log_finish_ms']:.1f} ms)"
    )
    moved = summary["schedules_vs_every_step"]
    print(
        f"implicit, controller called at every step: {python.steps} steps, "
        f"{python.wall_time:.3f} s wall, {python.realtime_factor:.1f}x real time (footfalls "
        f"differ from the run on schedules by {1e3 * moved['footfall_m']:.2g} mm)"  # type: ignore[index]
    )
    change = summary["half_step_change"]
    print(
        f"half step: footfalls move {1e3 * change['footfall_m']:.3f} mm, "  # type: ignore[index]
        f"apexes {1e3 * change['apex_m']:.3f} mm"
    )  # type: ignore[index]
    if not args.no_baseline:
        baseline = best_of(
            max(1, args.repeat // 2),
            lambda: run(robot, name, args.hops, duration, dt=BASELINE_DT, integrator="euler"),
        )
        summary["baseline_realtime_factor"] = baseline.realtime_factor
        summary["baseline_steps"] = baseline.steps
        summary["baseline_failure"] = str(baseline.failure) if baseline.failure else None
        summary["baseline_vs_implicit"] = compare(fast, baseline)
        summary["speedup"] = fast.realtime_factor / baseline.realtime_factor
        print(
            f"baseline (semi-implicit Euler, dt 1e-4, explicit PD): {baseline.steps} steps, "
            f"{baseline.wall_time:.3f} s wall, {baseline.realtime_factor:.1f}x real time"
        )
    else:
        summary["baseline_realtime_factor"] = None
    if args.against is not None:
        summary["side_by_side"] = side_by_side(Path(args.against), args.hops, args.repeat,
                                               not args.no_baseline)
    summary["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(json.dumps(summary, sort_keys=True))
    return 0


#: Times the section 4.1 run (and the baseline) with the API that old and new pinhop share
#: (hence the deprecated ``steady_state``); run in a subprocess with the checkout to time
#: first on PYTHONPATH.
_MEASURE = """
import json, sys, time
from pinhop.control.hopping import HoppingController
from pinhop.experiments.paper import steady_state
from pinhop.model.robot import load_robot
from pinhop.sim.log import TOUCHDOWN, LogRecorder, SimulationLog
from pinhop.sim.simulator import Simulator, event_driven
import pinhop
hops, baseline = int(sys.argv[1]), sys.argv[2] == "1"
robot = load_robot()
config = steady_state(hops=hops)
out = {"pinhop": pinhop.__file__}
for key, options in (("default", {}), ("baseline", {"dt": 1e-4, "integrator": "euler"})):
    if key == "baseline" and not baseline:
        continue
    controller = HoppingController(robot, list(config.hops), config.controller)
    q0, v0 = controller.initial_state()
    seen = [0]

    @event_driven
    def stop(observation, events):
        return sum(1 for e in events if e.kind == TOUCHDOWN) >= hops

    sim = Simulator(robot, progress=False, **options)
    start = time.perf_counter()
    result = sim.run(controller, q0, v0, 0.5 * (hops + 2), stop=stop)
    wall = time.perf_counter() - start
    feet = [list(map(float, e.foot)) for e in result.events if e.kind == TOUCHDOWN]
    out[key] = {"wall_s": wall, "steps": result.steps, "backend": result.log.meta.get("backend"),
                "footfalls": feet}
print(json.dumps(out))
"""


def _measure(checkout: Path | None, hops: int, baseline: bool) -> dict:
    env = dict(os.environ)
    if checkout is not None:
        env["PYTHONPATH"] = str(checkout) + os.pathsep + env.get("PYTHONPATH", "")
    done = subprocess.run(
        [sys.executable, "-c", _MEASURE, str(hops), "1" if baseline else "0"],
        capture_output=True, text=True, env=env, cwd=str(checkout or Path.cwd()), check=False,
    )
    if done.returncode != 0:
        raise SystemExit(f"timing {checkout or 'this checkout'} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def side_by_side(old: Path, hops: int, repeat: int, baseline: bool) -> dict:
    """Wall times of ``old`` and this checkout, alternating, best of ``repeat`` each."""
    here = Path(__file__).resolve().parent.parent
    runs: dict[str, list[dict]] = {"old": [], "new": []}
    for _ in range(max(1, repeat)):
        runs["old"].append(_measure(old, hops, baseline))
        runs["new"].append(_measure(here, hops, baseline))
    out: dict[str, object] = {"old": str(old)}
    for key in ("default", "baseline") if baseline else ("default",):
        best = {side: min(r[key]["wall_s"] for r in runs[side]) for side in runs}
        old_feet = np.array(runs["old"][0][key]["footfalls"])
        new_feet = np.array(runs["new"][0][key]["footfalls"])
        n = min(len(old_feet), len(new_feet))
        moved = float(np.abs(old_feet[:n] - new_feet[:n]).max()) if n else math.nan
        out[key] = {"old_wall_s": best["old"], "new_wall_s": best["new"],
                    "ratio_old_over_new": best["old"] / best["new"],
                    "old_backend": runs["old"][0][key]["backend"],
                    "new_backend": runs["new"][0][key]["backend"],
                    "steps": [runs["old"][0][key]["steps"], runs["new"][0][key]["steps"]],
                    "footfall_change_m": moved}
        print(f"side by side ({key}, best of {repeat}): old {best['old']:.3f} s "
              f"({out[key]['old_backend']}), new {best['new']:.3f} s "  # type: ignore[index]
              f"({out[key]['new_backend']}): ratio old/new {best['old'] / best['new']:.2f}, "  # type: ignore[index]
              f"footfalls moved {moved:.2e} m")
    return out


if __name__ == "__main__":
    sys.exit(main())
