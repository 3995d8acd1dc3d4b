"""pinhop's backend: the compiled physics step, driven from Python at the discrete instants.

The continuous dynamics (ground, integrator, flight projection, event location, actuator
law, failure criteria) run in C++ (``src/``, :mod:`pinhop.sim.native`). Python keeps
what is discrete: the controller's calls, the contact events, the stop condition, the
failure messages and the log. ``ph_run`` steps until something needs Python:

* a touch-down or take-off, and a :class:`~pinhop.control.interface.CommandSchedule`'s
  expiry: the controller is asked again (a new schedule, or a new command);
* a held :class:`~pinhop.control.interface.JointCommand`'s control instant (every step, or
  every ``control_period``), for a controller without schedules;
* the end of a log chunk (:class:`~pinhop.sim.log.LogRecorder` ``chunk_rows``): the rows go
  to the recorder (and its sink) and an ``AT_CHUNKS`` stop condition is asked;
* after every row when the stop condition polls at every step;
* a failure, the end.

A :class:`~pinhop.control.interface.ScheduledController` therefore runs whole phases in
C++ (about 1.3 us per step); any other controller is called at each control instant (its
cost plus about 8 us of binding per call).
"""

from __future__ import annotations

import ctypes
import math
import sys
import time as _time
from dataclasses import asdict
from typing import Any, Literal

import numpy as np
from tqdm import tqdm

from pinhop.control.interface import ContactInfo, Controller, Observation
from pinhop.errors import ConfigurationError, PinhopError, SimulationError
from pinhop.sim import native
from pinhop.sim.disturbance import PushTimeline
from pinhop.sim.ground import TIP_LIMIT
from pinhop.sim.inertia import effective_inertia_floor
from pinhop.sim.log import ContactEvent, FailureReport, LogRecorder
from pinhop.sim.native.layout import ENUMS
from pinhop.sim.setup import (
    DIVERGED_SPEED,
    EVENT_TOLERANCE,
    RISER_DEPTH,
    SimulationResult,
    SimulationSettings,
    drive_limits,
    failure_report,
)
from pinhop.sim.stop import Polling, StopCondition, verdict

_R_END, _R_EVENT, _R_EXPIRED = ENUMS["R_END"], ENUMS["R_EVENT"], ENUMS["R_EXPIRED"]
_R_FAILED, _R_BUFFER, _R_RECORDED = ENUMS["R_FAILED"], ENUMS["R_BUFFER"], ENUMS["R_RECORDED"]
_R_CONTROL, _R_ERROR = ENUMS["R_CONTROL"], ENUMS["R_ERROR"]
_FLIGHT = ENUMS["FLIGHT"]
_TOUCHDOWN = ENUMS["EVENT_TOUCHDOWN"]
_FAILURE_RISER = ENUMS["FAILURE_RISER"]
_NO_FORCE = np.zeros(2)
_NO_FORCE.flags.writeable = False
_LOG_DTYPES = {"phase": np.int8, "zmp_valid": np.bool_, "saturated": np.bool_}
_LOG_KEYS = ("t", "q", "v", "tau", "phase", "foot", "grf", "zmp", "zmp_valid", "saturated")


def _schedule_of(controller: Controller) -> Any:
    schedule = getattr(controller, "schedule", None)
    return schedule if callable(schedule) else None


def _expired(schedule: Any, time: float) -> SimulationError | None:
    if schedule.expired(time):
        return SimulationError(
            "the controller returned a schedule that has already expired "
            f"(at {schedule.expires_at:.6f} s, now {time:.6f} s)"
        )
    return None


class CompiledBackend:
    """The compiled physics step (:mod:`pinhop.sim.native`) behind the backend interface.

    Compiled models (Pinocchio's Model and the terrain, immutable) are cached by what they
    are built from; each run gets its own run data, so concurrent runs need no lock.
    """

    name = "compiled"
    _CACHE_SIZE = 8

    def __init__(self) -> None:
        self._models: dict[tuple, tuple[native.NativeModel, np.ndarray]] = {}

    def supports(self, settings: SimulationSettings, controller: Controller) -> str | None:
        """Why this backend cannot run the setup (None when it can)."""
        reason = native.unavailable_reason()
        if reason is not None:
            return reason
        terrain = settings.terrain
        if not all(callable(getattr(terrain, name, None)) for name in ("height", "slope")):
            return f"the terrain {terrain!r} has no height(x) and slope(x)"
        model = settings.robot.model
        kinds = [model.joints[j].shortname() for j in range(1, model.njoints)]
        if kinds != ["JointModelPlanar", "JointModelRZ", "JointModelRZ"]:
            return f"it supports a planar root and two revolute-Z joints, got {kinds}"
        if not callable(getattr(controller, "command", None)) and _schedule_of(controller) is None:
            return "the controller has neither command() nor schedule()"
        return None

    def model(self, settings: SimulationSettings) -> tuple[native.NativeModel, np.ndarray]:
        """The compiled model of the setup's robot and terrain, and its inertia floor.

        A terrain with a :meth:`~pinhop.sim.terrain.FlatTerrain.profile` (flat, steps,
        piecewise linear) is compiled as its pieces; any other is evaluated through
        callbacks of its ``height`` and ``slope`` (about 3x slower per step).
        """
        terrain = settings.terrain
        profile = getattr(terrain, "profile", None)
        callback = None
        if callable(profile):
            shape = profile()
            pieces = [np.asarray(getattr(shape, name), dtype=float)
                      for name in ("edges", "ref", "base", "slope")]
            key = native.model_key(settings.robot.model, pieces)
        else:
            # the cache holds the terrain, so its id is not reused while cached
            pieces = [np.zeros(0), np.zeros(1), np.zeros(1), np.zeros(1)]
            key = (*native.model_key(settings.robot.model, pieces), "callback", id(terrain))
            callback = terrain
        cached = self._models.get(key)
        if cached is None:
            if len(self._models) >= self._CACHE_SIZE:
                self._models.pop(next(iter(self._models)))
            edges, ref, base, slope = pieces
            cached = (native.NativeModel(settings.robot.model, edges, ref, base, slope,
                                         terrain=callback),
                      effective_inertia_floor(settings.robot.model))
            self._models[key] = cached
        return cached

    @staticmethod
    def config(settings: SimulationSettings, floor: np.ndarray) -> ctypes.Structure:
        """The compiled step's settings (NaN: a disabled check or no control period)."""
        cfg = native.PhConfig()
        crit, ground, params = settings.failure, settings.ground, settings.robot.params
        model = settings.robot.model
        cfg.dt_flight, cfg.dt_stance = settings.dt_flight, settings.dt_stance
        cfg.lift_off = settings.lift_off_clearance
        cfg.event_tol, cfg.riser_depth, cfg.diverged = EVENT_TOLERANCE, RISER_DEPTH, DIVERGED_SPEED
        for name, value in (
            ("min_cog", crit.min_cog_height), ("max_tilt", crit.max_body_tilt),
            ("zmp_tol", crit.zmp_tolerance), ("max_slip", crit.max_slip),
            ("max_pen", crit.max_penetration),
        ):
            setattr(cfg, name, math.nan if value is None else float(value))
        cfg.toe, cfg.heel = params.toe_length, params.heel_length
        cfg.max_tip = math.nan if crit.zmp_tolerance is None else TIP_LIMIT
        if not ground.resolved:
            raise ConfigurationError("the ground's damping must be resolved for the robot's mass")
        cfg.k, cfg.c, cfg.mu = ground.stiffness, ground.damping, ground.friction
        cfg.kt, cfg.ct = ground.tangential_stiffness, ground.tangential_damping
        period = settings.control_period
        cfg.control_period = math.nan if period is None else float(period)
        cfg.mass = float(sum(inertia.mass for inertia in model.inertias))
        cfg.floor[:] = [float(f) for f in floor]
        cfg.gravity[:] = [float(g) for g in model.gravity.linear[:2]]
        effort, speed = drive_limits(model)
        cfg.effort[:] = effort.tolist()
        cfg.speed_limit[:] = speed.tolist()
        cfg.projection = int(settings.flight_projection and settings.locates_events)
        cfg.integrator = ENUMS["INTEGRATOR_IMPLICIT" if settings.integrator == "implicit"
                               else "INTEGRATOR_EULER"]
        return cfg

    def run(
        self,
        settings: SimulationSettings,
        controller: Controller,
        q0: np.ndarray,
        v0: np.ndarray,
        t0: float,
        t_end: float,
        stop: StopCondition | None,
        recorder: LogRecorder,
    ) -> SimulationResult:
        """Simulate (see the module doc for where Python is called back)."""
        reason = self.supports(settings, controller)
        if reason is not None:
            raise ConfigurationError(f"the compiled backend cannot run this: {reason}")
        start = _time.perf_counter()
        model, floor = self.model(settings)
        return _Run(settings, model, floor, controller, recorder, stop).execute(
            q0, v0, t0, t_end, start
        )


class _Run:
    """The Python side of one compiled run."""

    def __init__(
        self,
        settings: SimulationSettings,
        model: native.NativeModel,
        floor: np.ndarray,
        controller: Controller,
        recorder: LogRecorder,
        stop: StopCondition | None,
    ) -> None:
        self.settings = settings
        self.native = native.NativeRun(model, CompiledBackend.config(settings, floor))
        self.lib = self.native.lib
        self.controller = controller
        self.recorder = recorder
        self.stop = stop
        self.state = native.PhState()
        # numpy views of the state's arrays (the library writes them in place)
        self._q = np.frombuffer(self.state.q, dtype=np.float64)
        self._v = np.frombuffer(self.state.v, dtype=np.float64)
        self._force = np.frombuffer(self.state.force, dtype=np.float64)
        self.source = native.PhSource()
        self.log = native.PhLog()
        self._log_t: np.ndarray | None = None
        self._held: Any = None  # the schedule or command in self.source (kept alive)
        self._rows: np.ndarray | None = None
        self.schedule = _schedule_of(controller)

    # -- state -------------------------------------------------------------------------

    def observe(self) -> Observation:
        """The observation of the current state (copies: the state changes in place)."""
        st = self.state
        q = self._q.copy()
        v = self._v.copy()
        q.flags.writeable = False
        v.flags.writeable = False
        foot = q[:2].copy()
        if st.mode != _FLIGHT:
            zmp = st.last_zmp
            info = ContactInfo(True, foot, self._force.copy(), None if zmp != zmp else zmp)
        else:
            info = ContactInfo(False, foot, _NO_FORCE, None)
        return Observation(st.t, q, v, info)

    def _set_source(self, item: Any) -> None:
        """Put a schedule or a command into the source and mark it fresh."""
        self.state.fresh = 1
        if item is self._held:
            return
        src = self.source
        if self.schedule is not None:
            table = item.table
            rows = table.rows
            src.kind = ENUMS["SOURCE_SCHEDULE"]
            src.start, src.step, src.duration = item.start, table.step, table.duration
            src.valid_until = item.expires_at
            src.n = rows.shape[0]
            self._rows = np.ascontiguousarray(rows, dtype=np.float64)  # alive while held
            src.rows = native.address(self._rows)
            src.kp[:] = item.kp.tolist()
            src.kd[:] = item.kd.tolist()
            window = item.zmp_window
            src.has_window = int(window is not None)
            src.window[:] = window if window is not None else (0.0, 0.0)
            src.has_bounds = 0
            sinkage = item.sinkage
            src.has_sink = int(sinkage is not None)
            if sinkage is not None:
                src.foothold[:] = sinkage.foothold
                src.levers[:] = (sinkage.lever_a, sinkage.lever_b)
        else:
            src.kind = ENUMS["SOURCE_COMMAND"]
            src.valid_until = math.inf
            src.q_ref[:] = item.q_ref.tolist()
            src.v_ref[:] = item.v_ref.tolist()
            src.tau_ff[:] = item.tau_ff.tolist()
            src.kp[:] = item.kp.tolist()
            src.kd[:] = item.kd.tolist()
            window, bounds = item.zmp_window, item.ankle_torque_bounds
            src.has_window = int(window is not None)
            src.window[:] = window if window is not None else (0.0, 0.0)
            src.has_bounds = int(bounds is not None)
            src.bounds[:] = bounds if bounds is not None else (0.0, 0.0)
        self._held = item

    def _ask(self, observation: Observation) -> None:
        """A new schedule or command from the controller (raises its PinhopError)."""
        if self.schedule is not None:
            schedule = self.schedule(observation)
            error = _expired(schedule, observation.time)
            if error is not None:
                raise error
            self._set_source(schedule)
        else:
            self._set_source(self.controller.command(observation))  # type: ignore[attr-defined]

    def _log_pointers(self) -> None:
        buffers, start, limit = self.recorder.writable()
        if buffers["t"] is not self._log_t:  # new or grown buffers
            for key in _LOG_KEYS:
                dtype = _LOG_DTYPES.get(key, np.float64)
                setattr(self.log, key, native.address(buffers[key], dtype))
            self._log_t = buffers["t"]
        self.state.log_size = start
        self.state.log_limit = limit

    # -- the loop ----------------------------------------------------------------------

    def execute(
        self, q0: np.ndarray, v0: np.ndarray, t0: float, t_end: float, started: float
    ) -> SimulationResult:
        """Run until ``t_end``, the stop condition or a failure."""
        self._setup(q0, v0, t0, t_end)
        bar = _progress_bar(self.settings.progress, t_end - t0)
        shown = t0
        st = self.state
        while True:
            self._log_pointers()
            code, horizon = self._run_stretch()
            outcome = self._on_return(code, horizon)
            if outcome == "run on":
                continue
            if outcome == "stop" or not self._call_back():
                break
            if st.t - shown > 0.05:
                bar.update(st.t - shown)
                shown = st.t
        bar.update(st.t - shown)
        bar.close()
        return self._finish(t0, started)

    def _setup(self, q0: np.ndarray, v0: np.ndarray, t0: float, t_end: float) -> None:
        """Start the native run at ``(q0, v0)``, ask the controller and poll the stop once."""
        settings, st = self.settings, self.state
        st.t = t0
        st.q[:] = [float(x) for x in q0]
        st.v[:] = [float(x) for x in v0]
        self.lib.ph_start(self.native.handle, ctypes.byref(st))
        self.recorder.begin(settings.robot.params)
        self._events = self.recorder.events
        observation = self.observe()
        self.controller.reset(observation)
        self._ask(observation)
        self._timeline = PushTimeline(settings.pushes, settings.robot.model, t0,
                                      st.mode == _FLIGHT)
        self._pushing = not self._timeline.empty
        stop = self.stop
        self._polling = stop.polling if stop is not None else None
        st.poll_every_step = int(self._polling is Polling.EVERY_STEP)
        self._end = t_end
        if stop is not None and self._polling is not Polling.EVERY_STEP:
            now, self._end = verdict(stop(observation, self._events), self._end)
            st.record_only = int(now)
        self._failure: FailureReport | None = None
        self._native_time = 0.0  # wall time inside the compiled loop [s]

    def _run_stretch(self) -> tuple[int, float]:
        """Run the native loop up to the next push instant or the end: (return code, horizon)."""
        st = self.state
        horizon = self._end
        if self._pushing:  # steps end on the pushes' instants, the force set for each stretch
            timeline = self._timeline
            horizon = min(self._end, timeline.next_instant(st.t, EVENT_TOLERANCE))
            active = timeline.active(st.t, EVENT_TOLERANCE)
            st.push_joint = active.joint
            st.push_point[:] = active.point
            st.push_force[:] = active.force
        started = _time.perf_counter()
        code = self.lib.ph_run(self.native.handle, ctypes.byref(st), ctypes.byref(self.source),
                               ctypes.byref(self.log), horizon)
        self._native_time += _time.perf_counter() - started
        self.recorder.commit(st.log_size)
        errors = self.native.model.callback_errors
        if errors:
            raised = errors[0]
            errors.clear()
            message = f"the terrain's height or slope raised {raised!r}"
            raise SimulationError(message) from raised
        return code, horizon

    def _on_return(self, code: int, horizon: float) -> Literal["stop", "run on", "ask"]:
        """What the native loop's return ``code`` means: stop, run on, or ask the controller."""
        st, settings, stop, events = self.state, self.settings, self.stop, self._events
        if code == _R_BUFFER:
            if self._polling is Polling.AT_CHUNKS and stop is not None:
                now, self._end = verdict(stop(self.observe(), events), self._end)
                if now:
                    st.record_only = 1
            return "run on"
        if code == _R_ERROR:
            raise SimulationError(self.native.error())
        if code == _R_FAILED:
            self._failure = self._failure or failure_report(st.failure, st.failure_value, st.t,
                                                            settings)
            return "stop"
        if code == _R_END:
            return "run on" if horizon < self._end else "stop"  # "run on": a push's instant
        if code == _R_RECORDED:
            if st.record_only or stop is None:
                return "stop"
            now, self._end = verdict(stop(self.observe(), events), self._end)
            return "stop" if now else "run on"
        if code == _R_EVENT:
            foot = np.array([st.event_foot[0], st.event_foot[1]])
            events.append(ContactEvent(float(st.event_t), int(st.event_kind), foot))
            if self._pushing:
                self._timeline.on_event(
                    "touchdown" if st.event_kind == _TOUCHDOWN else "takeoff", float(st.event_t)
                )
            if st.failure == _FAILURE_RISER:
                self._failure = failure_report(st.failure, st.failure_value, st.t, settings)
        elif code not in (_R_EXPIRED, _R_CONTROL):
            raise SimulationError(f"the compiled step returned the unknown code {code}")
        return "ask"

    def _call_back(self) -> bool:
        """Ask the controller and poll the stop condition; False when the run must end now."""
        st, stop = self.state, self.stop
        observation = self.observe()
        try:
            self._ask(observation)
        except PinhopError as exc:
            # e.g. the next hop cannot be planned from where the robot landed: stop with
            # a report and keep the log, as for a physical failure
            self._failure = FailureReport(st.t, "controller", f"the controller gave up: {exc}")
            return False
        if self._failure is not None:
            st.record_only = 1
        elif stop is not None and self._polling is not Polling.EVERY_STEP:
            now, self._end = verdict(stop(observation, self._events), self._end)
            st.record_only = int(now)
        return True

    def _finish(self, t0: float, started: float) -> SimulationResult:
        """The result: the recorder's log with the run's meta."""
        settings, st = self.settings, self.state
        wall = _time.perf_counter() - started
        meta: dict[str, Any] = {
            "backend": CompiledBackend.name,
            "integrator": settings.integrator_label,
            "dt_flight": settings.dt_flight,
            "dt_stance": settings.dt_stance,
            "control_period": settings.control_period,
            "steps": int(st.steps),
            "wall_time": wall,
            "native_time": self._native_time,
            "ground": asdict(settings.ground),
            "terrain": repr(settings.terrain),
            "pushes": [[w[0], w[1], *w[2].force_vector, w[2].body]
                       for w in self._timeline.windows],
            "t_start": float(t0),
            "t_end": float(st.t),
        }
        self._log_t = None  # no reference of ours keeps the recorder from shrinking its buffers
        result_log = self.recorder.finish(settings.robot.params, self._failure, meta)
        return SimulationResult(result_log, self._failure, wall, int(st.steps))


class _NoBar:
    """The progress bar of a run that shows none.

    A disabled tqdm still starts its monitor thread and its multiprocessing lock:
    milliseconds on a short run's first call.
    """

    def update(self, n: float) -> None:
        """Nothing to show."""

    def close(self) -> None:
        """Nothing to close."""


def _progress_bar(show: bool | None, duration: float) -> Any:
    """A tqdm bar over the simulated time (shown for runs of 5 s or more on a terminal)."""
    if show is None:
        show = duration >= 5.0 and sys.stderr.isatty()
    if not show:
        return _NoBar()
    return tqdm(total=duration, unit="s", desc="simulating", leave=False)
