"""Long runs in bounded memory: the streamed log equals the in-memory one, row for row.

A streamed run (``run_experiment(..., log_path=...)``) hands the log over in chunks; the
chunk size here is small and odd so that chunk boundaries fall everywhere (in flights, in
stances, next to events), and the result must not depend on where they fall.
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import asdict

import numpy as np
import pytest

from pinhop.atomic import TMP_PREFIX
from pinhop.errors import ConfigurationError
from pinhop.experiments.paper import (
    CompactRecord,
    measure_hops,
    planned_arrays,
    run_experiment,
    steady_state_config,
    transition_config,
)
from pinhop.experiments.streaming import StreamingNpzWriter
from pinhop.sim.log import LogRecorder, SimulationLog

CHUNK = 997  # rows: a prime, so that the boundaries move relative to the hops


def _same(a: object, b: object) -> bool:
    return a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))


@pytest.fixture(scope="module", params=["steady", "transition"])
def pair(request, tmp_path_factory):
    config = (steady_state_config if request.param == "steady" else transition_config)(6)
    folder = tmp_path_factory.mktemp(request.param)
    memory = run_experiment(config, progress=False)
    streamed = run_experiment(config, progress=False, log_path=folder / "log.npz",
                              chunk_rows=CHUNK, memory_rows=1000)
    streamed.write_log(folder / "log.npz")
    return memory, streamed, folder


def test_the_streamed_log_file_equals_the_in_memory_log(pair):
    memory, streamed, folder = pair
    expected = memory.log_arrays
    with np.load(folder / "log.npz") as npz:
        assert set(npz.files) == set(expected)
        for key, value in expected.items():
            if key == "meta_json":
                continue
            np.testing.assert_array_equal(npz[key], value, err_msg=key)
    loaded = SimulationLog.load(folder / "log.npz")
    assert len(loaded) == len(memory.log) > 5 * CHUNK
    assert [(e.time, e.kind) for e in loaded.events] == [
        (e.time, e.kind) for e in memory.log.events
    ]
    assert not [p for p in folder.iterdir() if p.name.startswith(TMP_PREFIX)]
    with zipfile.ZipFile(folder / "log.npz") as archive:  # numpy's own npz layout
        assert all(name.endswith(".npy") for name in archive.namelist())


def test_the_streamed_run_measures_the_same_hops(pair):
    memory, streamed, _ = pair
    assert memory.ok and streamed.ok
    assert len(streamed.hops) == len(memory.hops) == 6
    for a, b in zip(memory.hops, streamed.hops, strict=True):
        diff = {k: (v, getattr(b, k)) for k, v in asdict(a).items() if not _same(v, getattr(b, k))}
        assert not diff, diff
    # all but the last record were compacted once measured; the last is complete
    assert all(isinstance(r, CompactRecord) for r in streamed.records[:-1])
    assert not isinstance(streamed.records[-1], CompactRecord)
    assert streamed.summary()["hops"] == memory.summary()["hops"]


def test_the_streamed_run_keeps_every_kth_row_in_memory(pair):
    memory, streamed, _ = pair
    log = streamed.log
    every = log.meta["decimation"]
    rows = log.meta["rows"]
    assert rows == len(memory.log)
    assert every == math.ceil(6 * 0.4 * 3000 / 1000)  # the documented choice of k
    np.testing.assert_array_equal(log.t[:-1], memory.log.t[::every][: len(log.t) - 1])
    assert log.t[-1] == memory.log.t[-1]  # and the last row, so the time span is the run's
    assert streamed.simulation.simulated_time == memory.simulation.simulated_time
    arrays = streamed.log_arrays
    assert arrays["planned_foot"].shape == (len(log), 2)
    np.testing.assert_array_equal(arrays["planned_foot"][:-1],
                                  memory.log_arrays["planned_foot"][::every][: len(log) - 1])


def test_measurement_and_overlays_of_a_log_match_the_streamed_ones(pair):
    memory, _, _ = pair
    again = measure_hops(memory.robot, memory.log, memory.records, memory.config.friction)
    assert [asdict(h) for h in again] == [asdict(h) for h in memory.hops] or all(
        _same(v, getattr(b, k)) for a, b in zip(again, memory.hops, strict=True)
        for k, v in asdict(a).items()
    )
    overlays = planned_arrays(memory.log, memory.records)
    assert np.isfinite(overlays["planned_foot"]).all(axis=1).mean() > 0.9


def test_the_recorder_hands_over_bounded_chunks():
    from pinhop.model.robot import load_robot

    chunks = []
    recorder = LogRecorder(sink=lambda c: chunks.append({k: v.copy() for k, v in c.items()}),
                           chunk_rows=16)
    recorder.begin(load_robot().params)
    q = np.array([0.0, 0.0, 1.0, 0.0, 0.3, -0.2])
    for i in range(50):
        recorder.append(0.001 * i, q, np.zeros(5), np.zeros(5), i % 2 == 0, q[:2], np.zeros(2),
                        0.01 if i % 2 == 0 else None)
        assert recorder.buffered <= 16
    log = recorder.finish(load_robot().params)
    assert len(log) == 0 and [len(c["t"]) for c in chunks] == [16, 16, 16, 2]
    t = np.concatenate([c["t"] for c in chunks])
    np.testing.assert_array_equal(t, 0.001 * np.arange(50))
    valid = np.concatenate([c["zmp_valid"] for c in chunks])
    np.testing.assert_array_equal(valid, np.arange(50) % 2 == 0)  # no stale flags across chunks
    assert {"com", "vcom", "mu_G"} <= set(chunks[0])


def test_the_writer_refuses_inconsistent_chunks_and_cleans_up(tmp_path):
    writer = StreamingNpzWriter(tmp_path / "x.npz")
    writer.write({"t": np.zeros(3), "q": np.zeros((3, 2))})
    with pytest.raises(ConfigurationError, match="keys"):
        writer.write({"t": np.zeros(3)})
    with pytest.raises(ConfigurationError, match="changed"):
        writer.write({"t": np.zeros(3), "q": np.zeros((3, 3))})
    writer.abort()
    assert list(tmp_path.iterdir()) == []
    writer = StreamingNpzWriter(tmp_path / "y.npz", compress=False)
    for k in range(3):
        writer.write({"t": np.arange(4.0) + 4 * k, "phase": np.ones(4, dtype=np.int8)})
    writer.close({"meta_json": np.array("{}")})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["y.npz"]
    with np.load(tmp_path / "y.npz") as npz:
        np.testing.assert_array_equal(npz["t"], np.arange(12.0))
        assert npz["phase"].dtype == np.int8 and str(npz["meta_json"]) == "{}"


def test_log_every_writes_a_documented_fraction_of_the_steps(tmp_path, pair):
    memory, _, _ = pair
    config = memory.config
    path = tmp_path / "log.npz"
    thin = run_experiment(config, progress=False, log_path=path, chunk_rows=CHUNK, log_every=7)
    thin.write_log(path)
    assert thin.write_log(path) == path  # a second call writes nothing
    expected = memory.log_arrays
    with np.load(path) as npz:
        for key in ("t", "q", "theta3", "planned_foot", "zmp_valid"):
            np.testing.assert_array_equal(npz[key], expected[key][::7], err_msg=key)
    summary = thin.summary()
    assert summary["log_every"] == 7
    assert summary["log_rows"] == math.ceil(len(memory.log) / 7)
    # the hops are measured on every step, as without thinning
    assert summary["hops"] == memory.summary()["hops"]


def test_the_python_backend_streams_the_same_log(tmp_path):
    config = steady_state_config(2)
    memory = run_experiment(config, progress=False, backend="python")
    path = tmp_path / "log.npz"
    streamed = run_experiment(config, progress=False, backend="python", log_path=path,
                              chunk_rows=CHUNK)
    streamed.write_log(path)
    with np.load(path) as npz:
        for key, value in memory.log_arrays.items():
            if key != "meta_json":
                np.testing.assert_array_equal(npz[key], value, err_msg=key)
    assert streamed.ok and len(streamed.hops) == 2


def test_overlays_of_a_block_touch_only_the_records_around_it(pair, monkeypatch):
    """Linear time: a block of rows evaluates the plans of the hops it spans, not all."""
    from pinhop.experiments import overlays as paper  # where the overlays are filled

    memory, _, _ = pair
    calls = []
    real = paper._fill_overlays
    monkeypatch.setattr(paper, "_fill_overlays",
                        lambda record, *args: (calls.append(record.index), real(record, *args)))
    t = memory.log.t
    index = paper._RecordIndex(memory.records, float(t[-1]))
    middle = t[len(t) // 2: len(t) // 2 + 50]  # 50 rows inside one hop
    index.arrays(middle)
    assert 1 <= len(calls) <= 2, calls
    calls.clear()
    index.arrays(t)
    assert sorted(calls) == [r.index for r in memory.records]  # each record once


def test_the_meter_keeps_only_the_current_hop(pair):
    """Bounded memory: after each chunk the meter holds the rows since the last take-off."""
    from pinhop.experiments.paper import _meter

    memory, _, _ = pair
    arrays = memory.log.to_arrays()
    meter = _meter(memory.robot, memory.log.events)
    n = len(memory.log)
    longest_hop = max(np.diff(np.searchsorted(memory.log.t, memory.log.event_times(1))))
    for start in range(0, n, CHUNK):
        meter({k: arrays[k][start:start + CHUNK] for k in (
            "t", "q", "phase", "foot", "grf", "zmp", "zmp_valid", "vcom", "mu_G")})
        assert len(meter._pending["t"]) <= CHUNK + longest_hop
    assert len(meter.finish()) == len(memory.log.event_times(0))


def test_a_writer_dropped_without_close_removes_its_spills(tmp_path):
    import gc

    writer = StreamingNpzWriter(tmp_path / "x.npz")
    writer.write({"t": np.zeros(3)})
    assert any(p.name.startswith(TMP_PREFIX) for p in tmp_path.iterdir())
    del writer
    gc.collect()
    assert list(tmp_path.iterdir()) == []
