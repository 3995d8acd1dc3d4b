"""The simulator's contracts with the other parts: drive limits, log streaming, stop
conditions, the checked boundary, runs without a lock."""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pinocchio as pin
import pytest
from simhelpers import posture_controller, standing_configuration, unlimited_drives

from pinhop.control.hopping import HoppingController
from pinhop.errors import ConfigurationError, SimulationError
from pinhop.experiments.paper import steady_state_config
from pinhop.feasibility.guard import ConstraintViolationError
from pinhop.sim import native
from pinhop.sim.log import TOUCHDOWN, LogRecorder
from pinhop.sim.native import layout
from pinhop.sim.simulator import Simulator
from pinhop.sim.stop import Polling, StopCondition, as_stop_condition, at_chunks, event_driven

pytestmark = pytest.mark.usefixtures("native_or_skip")

HOPS = 6


def _steady(robot, hops=HOPS, recorder=None, stop=None, allow_infeasible=False, **options):
    config = steady_state_config(hops=hops)
    settings = dataclasses.replace(config.controller, allow_infeasible=allow_infeasible)
    controller = HoppingController(robot, list(config.hops), settings)
    q0, v0 = controller.initial_state()
    if stop is None:
        stop = event_driven(
            lambda o, events: sum(e.kind == TOUCHDOWN for e in events) >= hops
        )
    return Simulator(robot, progress=False, **options).run(
        controller, q0, v0, 0.5 * (hops + 2), stop=stop, recorder=recorder
    )


def _footfalls(result):
    return np.array([e.foot for e in result.events if e.kind == TOUCHDOWN])


def _with_knee_effort(robot, effort):
    model = pin.Model(robot.model)
    limits = model.effortLimit.copy()
    limits[3] = effort
    model.effortLimit = limits
    return dataclasses.replace(robot, model=model)


# -- contract 1: drive limits ------------------------------------------------------------


def test_the_urdf_drive_limits_leave_the_paper_run_unchanged(robot):
    limited, free = _steady(robot), _steady(unlimited_drives(robot))
    assert limited.ok and not limited.log.saturated.any()
    assert limited.log.saturated.shape == (len(limited.log), 3)
    # within the limits, the run is the unlimited one bit for bit
    np.testing.assert_array_equal(_footfalls(limited), _footfalls(free))
    np.testing.assert_array_equal(limited.log.q, free.log.q)


def test_a_hop_beyond_the_knee_drive_saturates_and_loses_accuracy(robot):
    # the hops swing the knee at up to 12.9 rad/s: a drive whose torque vanishes at
    # 10 rad/s cannot follow (a weaker effort alone, down to 60 N m, is absorbed by the
    # controller: 0.6 mm; measured here 29 mm)
    free = _steady(unlimited_drives(robot))
    model = pin.Model(robot.model)
    limits = model.velocityLimit.copy()
    limits[3] = 10.0
    model.velocityLimit = limits
    slow_robot = dataclasses.replace(robot, model=model)
    # the feasibility guard sees it coming: the planned knee swing exceeds the drive
    with pytest.raises(ConstraintViolationError, match="knee_speed"):
        _steady(slow_robot)
    slow = _steady(slow_robot, allow_infeasible=True)
    assert slow.log.saturated[:, 1].sum() > 100  # the knee was at its limit
    assert not slow.log.saturated[:, 0].any()  # never the ankle (the ground's torque)
    if slow.ok:
        n = min(len(_footfalls(slow)), len(_footfalls(free)))
        moved = np.abs(_footfalls(slow)[:n, 0] - _footfalls(free)[:n, 0]).max()
        assert moved > 5e-3  # centimetres off the plan (the unlimited run is within 0.3 mm)
    else:
        assert slow.failure is not None


def test_a_knee_without_effort_cannot_hop(robot):
    # URDF effort 0 is a drive that gives nothing (it used to hop regardless): the guard
    # refuses the robot, and simulated anyway it fails
    weak = _with_knee_effort(robot, 0.0)
    with pytest.raises(ConfigurationError, match="knee"):
        _steady(weak)
    result = _steady(weak, allow_infeasible=True)
    assert not result.ok
    assert result.log.saturated[:, 1].any()


def test_the_torque_falls_to_zero_at_the_speed_limit(robot):
    # a knee driven hard towards +: its torque is capped by effort (1 - w / w_max)
    q0 = standing_configuration(robot, height=1.0)
    from pinhop.control.interface import JointCommand, joint_positions

    class Drive:
        def reset(self, observation):
            self.q0 = joint_positions(observation.q)

        def command(self, observation):
            return JointCommand(q_ref=self.q0 + [0.0, 3.0, 0.0], kp=[0.0, 1e5, 0.0])

    result = Simulator(robot, dt=1e-4).run(Drive(), q0, np.zeros(5), 0.05)
    log = result.log
    effort = float(robot.model.effortLimit[3])
    w_max = float(robot.model.velocityLimit[3])
    rows = log.saturated[:, 1]
    assert rows.sum() > 10
    w = log.v[rows, 3]
    expected = effort * np.clip(1.0 - w / w_max, 0.0, 1.0)
    np.testing.assert_allclose(log.tau[rows, 3], expected, rtol=1e-12, atol=1e-9)
    assert w.max() < w_max  # the drive never exceeds its speed


# -- contract 2: log streaming -----------------------------------------------------------


def test_a_recorder_with_a_sink_streams_chunks_and_keeps_memory_bounded(robot):
    reference = _steady(robot, hops=3)
    chunks = []
    recorder = LogRecorder(sink=lambda rows: chunks.append(rows), chunk_rows=1000)
    streamed = _steady(robot, hops=3, recorder=recorder)
    assert len(streamed.log) == 0  # the rows went to the sink
    assert [(e.time, e.kind) for e in streamed.events] == [
        (e.time, e.kind) for e in reference.events
    ]
    assert streamed.failure is None and streamed.log.meta["steps"] == reference.steps
    assert all(len(c["t"]) == 1000 for c in chunks[:-1]) and 0 < len(chunks[-1]["t"]) <= 1000
    assert recorder.buffered == 0 and recorder.capacity <= 1000  # bounded buffers
    for key in ("t", "q", "v", "tau", "phase", "com", "vcom", "mu_G", "foot", "grf", "zmp",
                "zmp_valid", "saturated"):
        joined = np.concatenate([c[key] for c in chunks])
        np.testing.assert_array_equal(joined, getattr(reference.log, key), err_msg=key)
    assert streamed.simulated_time == pytest.approx(reference.simulated_time, abs=1e-12)


def test_the_compiled_loop_returns_at_every_chunk_boundary(robot):
    # an AT_CHUNKS condition is asked at least every chunk_rows steps: count its calls
    calls = []

    @at_chunks
    def stop(observation, events):
        calls.append(observation.time)
        return False

    q0 = standing_configuration(robot, height=0.005)
    recorder = LogRecorder(chunk_rows=100)
    result = Simulator(robot).run(posture_controller(robot, q0), q0, np.zeros(5), 1.0,
                                  stop=stop, recorder=recorder)
    rows = len(result.log)
    assert rows > 1000
    assert len(calls) >= rows // 100  # once per chunk at least (and at the events)
    gaps = np.diff(np.searchsorted(result.log.t, calls))
    assert gaps.max() <= 100


def test_the_saturation_flags_survive_the_file_and_old_files_load(tmp_path, robot):
    result = _steady(robot, hops=1)
    log = dataclasses.replace(result.log, saturated=np.tile([False, True, False],
                                                            (len(result.log), 1)))
    path = log.save(tmp_path / "run.npz")
    from pinhop.sim.log import SimulationLog

    np.testing.assert_array_equal(SimulationLog.load(path).saturated, log.saturated)
    arrays = dict(np.load(path))
    del arrays["saturated"]  # a log written before the column existed
    np.savez(tmp_path / "old.npz", **arrays)
    old = SimulationLog.load(tmp_path / "old.npz")
    assert old.saturated.shape == (len(log), 3) and not old.saturated.any()


def test_a_recorder_rejects_a_bad_chunk_size():
    with pytest.raises(SimulationError, match="chunk_rows"):
        LogRecorder(chunk_rows=0)


# -- contract 3: stop conditions ---------------------------------------------------------


def test_stop_conditions_are_typed_and_plain_callables_poll_every_step(robot):
    def plain(observation, events):
        return False

    assert as_stop_condition(plain).polling is Polling.EVERY_STEP
    assert event_driven(plain).polling is Polling.AT_EVENTS
    assert at_chunks(plain).polling is Polling.AT_CHUNKS
    assert as_stop_condition(None) is None
    with pytest.raises(ConfigurationError, match="callable"):
        as_stop_condition(42)
    with pytest.raises(ConfigurationError, match="Polling"):
        StopCondition(plain, "every-step")  # type: ignore[arg-type]


def test_an_at_chunks_condition_set_from_outside_stops_the_run(robot):
    flag = threading.Event()
    seen = []

    @at_chunks
    def stop(observation, events):
        seen.append(observation.time)
        if len(seen) == 3:
            flag.set()  # as a signal handler would, between two polls
        return flag.is_set() and len(seen) > 3

    result = _steady(robot, hops=20, recorder=LogRecorder(chunk_rows=500), stop=stop)
    assert result.ok and len(result.log) < 2500
    assert result.log.t[-1] == pytest.approx(seen[-1], abs=1e-12)


# -- the boundary ------------------------------------------------------------------------


def test_the_compiled_boundary_matches_layout_field_by_field():
    lib = native.load()
    assert native.boundary_mismatch(lib) is None
    built = native.compiled_fields(lib)
    assert len(built) == sum(len(f) for f in layout.STRUCTS.values())
    assert ("PhState", "q", native.PhState.q.offset, "f64", 6) in built
    assert native.compiled_enums(lib) == layout.ENUMS  # every enum, as compiled


def test_a_field_moved_on_one_side_is_refused(monkeypatch):
    lib = native.load()
    fields = list(layout.STRUCTS["PhState"])
    fields[1], fields[2] = fields[2], fields[1]  # q and v swapped in the Python mirror
    moved = type("PhState", (native.ctypes.Structure,), {"_fields_": [
        (name, getattr(native.ctypes, layout.TYPES[kind][1]) * count if count > 1
         else getattr(native.ctypes, layout.TYPES[kind][1])) for name, kind, count in fields
    ]})
    monkeypatch.setitem(native.STRUCTURES, "PhState", moved)
    reason = native.boundary_mismatch(lib)
    assert reason is not None and "PhState.q" in reason and "offset" in reason
    monkeypatch.setitem(layout.ENUMS, "R_EVENT", 99)
    monkeypatch.setitem(native.STRUCTURES, "PhState", native.PhState)
    reason = native.boundary_mismatch(lib)
    assert reason is not None and "R_EVENT" in reason


def test_the_header_is_generated_from_layout_into_the_build_dir(tmp_path):
    from pinhop.native import build

    header = build.generate_header(tmp_path)
    text = header.read_text()
    assert header.parent == tmp_path and "do not edit" in text
    for struct, fields in layout.STRUCTS.items():
        assert f"struct {struct} {{" in text
        for name, _, _ in fields:
            assert f'"{struct}", "{name}"' in text
    library = build.FASTLOOP
    for folder in (library.directory, library.directory / "src"):  # never in the checkout
        assert not (folder / build.HEADER_NAME).exists()
    sources = library.sources()
    assert sources and all(path.suffix in (".cpp", ".h") for path in sources)
    assert library.source_hash() != library.source_hash(layout=sources[0])  # the layout counts


# -- runs without a lock -----------------------------------------------------------------


def test_two_runs_on_one_simulator_at_once_need_no_lock(robot):
    q0 = standing_configuration(robot, height=0.02)
    sim = Simulator(robot)
    sequential = sim.run(posture_controller(robot, q0), q0, np.zeros(5), 0.5)
    results = [None, None]

    def job(i):
        results[i] = sim.run(posture_controller(robot, q0), q0, np.zeros(5), 0.5)

    threads = [threading.Thread(target=job, args=(i,)) for i in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for result in results:
        np.testing.assert_array_equal(result.log.q, sequential.log.q)
