"""Sweeps: serial, process pool and Dask give identical tables; interrupted sweeps resume."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from extras import require

pa = require("pyarrow", "table")
pq = require("pyarrow.parquet", "table")

from pinhop.cli import main  # noqa: E402
from pinhop.feasibility import sweep as sweep_module  # noqa: E402
from pinhop.feasibility.sweep import (  # noqa: E402
    SweepInterrupted,
    SweepSpec,
    chunk_folder,
    run_sweep,
)
from pinhop.feasibility.table import COLUMNS, read_table  # noqa: E402

TOML = """
mode = "grid"
chunk_size = 16
[axes.velocity]
range = [0.8, 1.3]
count = 4
unit = "m/s"
[axes.step_length]
range = [300, 500]
count = 5
unit = "mm"
[axes.touchdown_theta3]
values = [78, 82]
unit = "deg"
[fixed]
clearance_height = { value = 6, unit = "cm" }
"""


@pytest.fixture
def spec(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text(TOML)
    return SweepSpec.from_toml(path)


def _same(a, b):
    """Row for row, bit for bit (NaN included), and the same metadata."""
    assert a.column_names == b.column_names
    assert a.num_rows == b.num_rows
    for name in a.column_names:
        x = a.column(name).to_numpy(zero_copy_only=False)
        y = b.column(name).to_numpy(zero_copy_only=False)
        if x.dtype.kind == "f":
            assert np.array_equal(x.view(np.int64), y.view(np.int64)), name
        else:
            assert np.array_equal(x, y), name
    assert a.schema.metadata == b.schema.metadata


def test_toml_units_and_rows(spec):
    assert spec.size == 40 and spec.chunk_count == 3
    cols = spec.chunk_columns(0)
    # C order over (velocity, step_length, touchdown_theta3): 16 rows span 2 velocities
    np.testing.assert_allclose(np.unique(cols["step_length"]), [0.3, 0.35, 0.4, 0.45, 0.5])
    np.testing.assert_allclose(np.unique(cols["velocity"]), [0.8, 0.8 + 0.5 / 3])
    assert cols["clearance_height"][0] == pytest.approx(0.06)
    last = spec.chunk_columns(2)
    assert last["index"].tolist() == list(range(32, 40))
    assert last["touchdown_theta3"][-1] == pytest.approx(math.radians(82))


def test_serial_process_pool_and_dask_tables_are_identical(spec, tmp_path):
    distributed = require("distributed", "cluster")
    serial = run_sweep(spec, tmp_path / "serial.parquet", workers=1, progress=False)
    pool = run_sweep(spec, tmp_path / "pool.parquet", workers=2, progress=False)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address=None,
    ) as cluster, distributed.Client(cluster) as client:
        dask = run_sweep(spec, tmp_path / "dask.parquet", scheduler=client, progress=False)
        assert len(client.scheduler_info()["workers"]) == 2
        # the command line connects by address (its own client, closed after the sweep)
        toml = tmp_path / "grid.toml"
        code = main(["sweep", str(toml), "--out", str(tmp_path / "cli.parquet"), "--quiet",
                     "--scheduler", cluster.scheduler_address])
        assert code == 0
    tables = [pq.read_table(r.path) for r in (serial, pool, dask)]
    _same(tables[0], tables[1])
    _same(tables[0], tables[2])
    _same(tables[0], pq.read_table(tmp_path / "cli.parquet"))
    assert serial.rows == 40 and serial.chunks_computed == 3
    assert not chunk_folder(serial.path).exists()
    table = read_table(serial.path)
    assert table.metadata["sweep"]["chunk_size"] == 16
    assert table.metadata["pinhop_version"]
    assert list(table.columns) == list(COLUMNS)
    assert table["feasible"].sum() == serial.feasible > 0


def test_an_interrupted_sweep_resumes_without_recomputing(spec, tmp_path, monkeypatch):
    out = tmp_path / "t.parquet"
    evaluated: list[int] = []
    real = sweep_module.run_chunk

    def counting(settings, chunk):
        evaluated.append(chunk)
        return real(settings, chunk)

    monkeypatch.setattr(sweep_module, "run_chunk", counting)

    def stop_after_two(chunk):
        if len(evaluated) == 2:
            raise KeyboardInterrupt

    with pytest.raises(SweepInterrupted) as info:
        run_sweep(spec, out, workers=1, progress=False, on_chunk=stop_after_two)
    assert info.value.done == 2 and info.value.total == 3
    assert not out.exists()  # never a half-written table
    saved = sorted(p.name for p in chunk_folder(out).glob("chunk-*.parquet"))
    assert saved == ["chunk-0000000.parquet", "chunk-0000001.parquet"]
    assert not list(chunk_folder(out).glob(".*tmp"))
    first = list(evaluated)
    report = run_sweep(spec, out, workers=1, progress=False)
    assert evaluated[len(first):] == [2]  # only the missing chunk
    assert (report.chunks_computed, report.chunks_reused) == (1, 2)
    monkeypatch.setattr(sweep_module, "run_chunk", real)
    whole = run_sweep(spec, tmp_path / "whole.parquet", workers=1, progress=False)
    _same(pq.read_table(out), pq.read_table(whole.path))


def test_a_chunk_folder_of_another_sweep_is_refused(spec, tmp_path):
    out = tmp_path / "t.parquet"
    chunk_folder(out).mkdir()
    (chunk_folder(out) / "sweep.json").write_text(json.dumps({"digest": "other"}))
    with pytest.raises(Exception, match="another sweep"):
        run_sweep(spec, out, workers=1, progress=False)


def test_random_sweeps_are_seeded(tmp_path):
    spec = SweepSpec.from_dict({
        "mode": "random", "samples": 50, "seed": 3, "chunk_size": 20,
        "axes": {"velocity": {"range": [0.8, 1.4]}, "step_height": {"range": [-2, 2],
                                                                     "unit": "cm"}},
    })
    a, b = spec.chunk_columns(1), spec.chunk_columns(1)
    np.testing.assert_array_equal(a["velocity"], b["velocity"])
    assert a["step_height"].min() >= -0.02 and a["step_height"].max() <= 0.02
    assert not np.array_equal(spec.chunk_columns(0)["velocity"], a["velocity"])


@pytest.mark.parametrize("text, message", [
    ("mode = 'grid'\n[axes.speed]\nrange = [1, 2]\ncount = 2\n", "unknown input"),
    ("[axes.velocity]\nrange = [1, 2]\ncount = 2\nunit = 'deg'\n", "unit 'deg'"),
    ("[axes.velocity]\nrange = [1, 2]\n", "count"),
    ("mode = 'random'\n[axes.velocity]\nrange = [1, 2]\n", "samples"),
])
def test_bad_sweep_files_are_one_line_errors(tmp_path, capsys, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["sweep", str(path), "--out", str(tmp_path / "t.parquet")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_the_cli_writes_the_table(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(TOML.replace("count = 5", "count = 2"))
    out = tmp_path / "t.parquet"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    assert "16 candidates" in capsys.readouterr().out
    assert pq.read_table(out).num_rows == 16


def test_ctrl_c_on_the_command_keeps_finished_chunks_and_leaves_no_process(tmp_path):
    """A real SIGINT to ``pinhop sweep`` on a process pool: exit 130, chunks kept, resumable."""
    import os
    import signal
    import subprocess
    import sys
    import time

    path = tmp_path / "long.toml"
    path.write_text(
        'mode = "random"\nsamples = 12000\nseed = 1\nchunk_size = 200\n'
        "[axes.velocity]\nrange = [0.8, 1.3]\n"
    )
    out = tmp_path / "t.parquet"
    mark = f"PINHOP_SWEEP_TEST={os.getpid()}-{time.monotonic_ns()}"
    env = dict(os.environ, PINHOP_SWEEP_TEST=mark.split("=", 1)[1])
    proc = subprocess.Popen(
        [sys.executable, "-m", "pinhop", "sweep", str(path), "--out", str(out),
         "--workers", "2", "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )
    folder = chunk_folder(out)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(folder.glob("chunk-*.parquet"))) < 2:
        time.sleep(0.05)
    assert len(_marked(mark)) >= 3  # the command, the fork server, the workers
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "resume" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
    kept = len(list(folder.glob("chunk-*.parquet")))
    assert 2 <= kept < 60
    # no worker left behind: no process carries the environment the command was given
    time.sleep(0.5)
    assert _marked(mark) == []
    spec = SweepSpec.from_toml(path)
    report = run_sweep(spec, out, workers=1, progress=False)
    assert report.chunks_reused == kept and report.chunks_computed == 60 - kept
    assert report.rows == 12000


def _marked(mark: str) -> list[int]:
    """Processes whose environment holds ``mark``."""
    import os

    found = []
    for pid in os.listdir("/proc"):
        if pid.isdigit():
            try:
                with open(f"/proc/{pid}/environ", "rb") as stream:
                    environ = stream.read().decode(errors="replace")
            except OSError:
                continue
            if mark in environ.split("\0"):
                found.append(int(pid))
    return found
