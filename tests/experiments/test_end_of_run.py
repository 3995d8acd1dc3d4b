"""The end of a run is judged as its hops are: a hop ends at its touch-down (issue 11).

With friction 0.25 every step of section 4.1 lands within 1.5 mm of 0.4 m, but in the 20 ms
the run holds the robot after the last touch-down (to log its footfall; no stance is
planned there) the foot slides just over the 2 mm slip limit. That is reported, not a
failure; a slip before the last touch-down still fails the run.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pinhop.cli import main
from pinhop.experiments.paper import run_experiment, steady_state_config
from pinhop.sim.ground import GroundParameters


def _run(friction: float, hops: int):
    ground = GroundParameters(friction=friction)
    config = steady_state_config(hops, ground=ground, friction=friction)
    return run_experiment(config, progress=False)


def test_friction_025_completes_although_the_final_hold_slides():
    result = _run(0.25, 20)
    assert result.ok, result.simulation.failure
    assert result.simulation.failure is None
    assert len(result.hops) == 20
    steps = result.hops.column("step_length")
    assert np.max(np.abs(steps - 0.4)) < 1.5e-3  # every step landed
    # the hold's slide is kept as a note, after the last touch-down
    assert result.after_end is not None and "slipped" in result.after_end
    note_time = float(result.after_end.split("t = ")[1].split(" s")[0])
    assert note_time > result.hops[-1].touchdown_time
    assert result.log.meta["after_last_touchdown"] == result.after_end
    summary = result.summary()
    assert summary["completed"] is True and summary["failure"] is None
    assert "slipped" in summary["after_last_touchdown"]


def test_a_slip_before_the_last_touchdown_still_fails():
    result = _run(0.1, 6)
    failure = result.simulation.failure
    assert not result.ok and failure is not None and failure.kind == "slipped"
    assert result.after_end is None
    assert len(result.hops) < 6 and failure.time < 6 * 0.39


def test_cli_friction_025_exits_zero(tmp_path, capsys):
    out = tmp_path / "f025"
    code = main(["run", "steady", "--friction", "0.25", "--no-viz", "--quiet", "--out",
                 str(out)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert "after the last touch-down (not a failure)" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is True
    with np.load(out / "log.npz") as npz:
        assert str(npz["failure_kind"]) == ""  # the log agrees: no failure
        assert "after_last_touchdown" in json.loads(str(npz["meta_json"]))


@pytest.mark.parametrize("friction", [0.25])
def test_the_hold_is_what_slides(friction):
    """The slip happens after the last touch-down, not in any hop's own stance."""
    result = _run(friction, 20)
    log = result.log
    last_touchdown = result.hops[-1].touchdown_time
    # the slide stopped the run inside the 20 ms hold that follows the last touch-down
    assert last_touchdown < log.t[-1] <= last_touchdown + 0.02 + 1e-9
    assert result.after_end.startswith(f"t = {log.t[-1]:.4f} s")
