"""``pinhop run`` under SIGINT, SIGTERM and SIGKILL: what was computed is kept, no temp file.

The signals are real: a subprocess runs ``pinhop run steady`` with many hops, the test
waits until the log is streaming (its first spill file appears, i.e. the simulation is
well under way) and signals it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pinhop.atomic import TMP_PREFIX, atomic_path
from pinhop.cli import main
from pinhop.experiments import outputs
from pinhop.sim.log import TAKEOFF, TOUCHDOWN, SimulationLog

#: Long enough that the run is still simulating when the signal arrives (~155 s simulated).
HOPS = 400


def _start(out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "pinhop", "run", "steady", "--hops", str(HOPS), "--out",
         str(out), "--quiet", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


def _wait_for_spill(proc: subprocess.Popen, out: Path, timeout: float = 60.0) -> None:
    """Wait until the run streams its log (a temporary spill file exists in ``out``)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if list(out.glob(TMP_PREFIX + "*-log.t.bin")):
            return
        if proc.poll() is not None:
            pytest.fail(f"the run ended before it was signalled: {proc.communicate()}")
        time.sleep(0.02)
    proc.kill()
    pytest.fail("the run never started streaming its log")


def _temporaries(out: Path) -> list[Path]:
    return sorted(p for p in out.rglob("*") if p.name.startswith(TMP_PREFIX))


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_the_run_and_keeps_a_consistent_partial_log(tmp_path, sig, code):
    out = tmp_path / "run"
    extra = () if sig == signal.SIGINT else ("--no-viz",)  # one of them with the figures
    proc = _start(out, *extra)
    _wait_for_spill(proc, out)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and f"stopped by {sig.name}" in lines[0], stderr
    assert "Traceback" not in stderr and stdout == ""
    assert _temporaries(out) == []

    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False
    assert summary["failure"] is None
    assert summary["stopped"]["reason"] == sig.name
    assert summary["outputs_missing"] == []
    assert summary["outputs"]["log"] == ["log.npz"]
    if sig == signal.SIGINT:  # the figures of the partial run are written too
        assert summary["outputs"]["figures"] and summary["outputs"]["playback"]
        for name in (*summary["outputs"]["figures"], *summary["outputs"]["playback"]):
            assert (out / name).is_file(), name

    log = SimulationLog.load(out / "log.npz")  # the partial log loads...
    n = len(log)
    assert n == summary["log_rows"] > 65536  # more than one chunk was streamed
    assert np.all(np.diff(log.t) > 0.0)  # ...is one run, in order, without gaps or repeats
    assert log.t[0] == 0.0
    assert log.t[-1] == pytest.approx(summary["stopped"]["time"], abs=1e-12)
    assert 1.0 < log.t[-1] < 0.5 * HOPS * 0.39  # stopped well before the end
    with np.load(out / "log.npz") as npz:  # every per-row array has every row
        for key in ("q", "v", "tau", "com", "vcom", "mu_G", "grf", "theta3", "planned_foot"):
            assert npz[key].shape[0] == n, key
        np.testing.assert_allclose(
            npz["theta3"], np.arctan2(log.q[:, 3], log.q[:, 2]) + log.q[:, 4] + log.q[:, 5]
        )
    assert all(log.t[0] <= e.time <= log.t[-1] for e in log.events)
    kinds = [e.kind for e in log.events]
    assert kinds[0] == TAKEOFF  # the robot starts at the first take-off
    assert all(a != b for a, b in zip(kinds, kinds[1:], strict=False))  # they alternate
    # the hops measured are those whose touch-down happened before the stop
    touchdowns = sum(k == TOUCHDOWN for k in kinds)
    assert 1 <= len(summary["hops"]) <= touchdowns
    assert summary["hops"][-1]["touchdown_time"] <= log.t[-1]


def test_a_later_run_removes_the_leftovers_of_a_hard_kill(tmp_path):
    out = tmp_path / "run"
    proc = _start(out, "--no-viz")
    _wait_for_spill(proc, out)
    proc.send_signal(signal.SIGKILL)  # no handler can run: the spills stay
    proc.communicate(timeout=60)
    left = _temporaries(out)
    assert left, "a hard kill should leave the spill files behind"
    assert main(["run", "steady", "--hops", "1", "--out", str(out), "--quiet", "--no-viz",
                 "--json"]) == 0
    assert _temporaries(out) == []


def test_a_signal_while_the_outputs_are_written_keeps_the_summary_honest(
    tmp_path, monkeypatch, capsys
):
    """SIGTERM lands inside a plug-in writer: that output is abandoned, the summary says so."""

    def slow_figures(result, out_dir):
        target = Path(out_dir) / "figures" / "first.png"
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"one figure")
        with atomic_path(Path(out_dir) / "figures" / "second.png") as tmp:
            tmp.write_bytes(b"half a figure")
            os.kill(os.getpid(), signal.SIGTERM)  # handled: raises in here
            time.sleep(5)
        raise AssertionError("the signal did not interrupt the writer")

    def never(result, out_dir):
        raise AssertionError("no output is written after the interruption")

    monkeypatch.setattr(outputs, "output_writers", lambda: [("figures", slow_figures),
                                                            ("playback", never)])
    out = tmp_path / "run"
    code = main(["run", "steady", "--hops", "2", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 143
    assert len(err) == 1 and "while writing the outputs" in err[0]
    assert _temporaries(out) == []
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False  # the run finished, but its outputs did not
    assert summary["stopped"]["interrupted_output"] == "figures"
    assert summary["outputs_missing"] == ["figures", "playback"]
    assert summary["outputs"]["log"] == ["log.npz"]
    assert summary["outputs"]["figures (incomplete)"] == ["figures/first.png"]
    assert not (out / "figures" / "second.png").exists()
    assert len(SimulationLog.load(out / "log.npz")) > 100


def test_the_guard_defers_a_first_signal_while_simulating_and_logging():
    from pinhop.cli.signals import SignalGuard

    with SignalGuard() as guard:
        for phase in ("simulating", "log"):
            guard.received.clear()
            guard.phase(phase)
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.01)  # the handler runs between bytecodes
            assert guard.reason() == "SIGTERM"  # recorded, nothing raised
            with pytest.raises(KeyboardInterrupt):  # a second one is obeyed at once
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1)
        guard.phase("figures")
        guard.received.clear()
        with pytest.raises(KeyboardInterrupt):  # a figure is abandoned at the first
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
        guard.phase("summary")
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)
        assert [s.name for s in guard.received] == ["SIGINT", "SIGINT", "SIGTERM"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_a_failing_output_writer_costs_neither_the_others_nor_the_summary(tmp_path,
                                                                          monkeypatch):
    def broken(result, out_dir):
        raise ValueError("no figure today")

    def playback(result, out_dir):
        path = Path(out_dir) / "playback.html"
        path.write_text("<html></html>")
        return [path]

    monkeypatch.setattr(outputs, "output_writers", lambda: [("figures", broken),
                                                            ("playback", playback)])
    from pinhop.experiments.paper import run_experiment, steady_state_config

    result = run_experiment(steady_state_config(1), progress=False)
    with pytest.raises(ValueError, match="no figure today"):
        outputs.write_outputs(result, tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["completed"] is False
    assert summary["outputs_failed"] == {"figures": "ValueError: no figure today"}
    assert summary["outputs"]["playback"] == ["playback.html"]
    assert summary["outputs_missing"] == ["figures"]
