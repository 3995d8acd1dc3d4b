"""Acceptance of the paper's experiments (section 4) closed loop, with the issue's tolerances.

Each experiment runs once per module (fixtures) with the default ground, controller and
integrator steps, whatever the simulator's defaults are at the time. The tolerances are the
issue's acceptance figures, reached by an independent exploration; each states its reason.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from native_support import require_native

from pinhop.cli import main
from pinhop.control.hopping import ControllerSettings, TrackingGains
from pinhop.experiments.outputs import write_outputs
from pinhop.experiments.paper import (
    ExperimentConfig,
    run_experiment,
    steady_state_config,
    transition_config,
)
from pinhop.sim.ground import GroundParameters

STEADY_HOPS = 20
TRANSITION_HOPS = 8
HALVED_HOPS = 5
NU, LAMBDA = 1.0, 0.4  # section 4.1's objectives [m/s], [m]
THETA3_TD = math.radians(80.0)  # section 4.1's body angle at touch-down [rad]
SUMMARY_HOP_KEYS = {
    "step_length", "step_height", "flight_velocity", "foot_apex", "foot_apex_planned",
    "theta3_touchdown", "mu_G", "mu_G_planned", "zmp_margin", "friction_margin",
}


def _run(config: ExperimentConfig, backend: str = "auto"):
    return run_experiment(config, progress=False, backend=backend)


# The section 4.1 acceptance on the one (compiled) physics; its pure-Python oracle gives the
# same run to round-off (tests/sim/test_oracle_runs.py).
@pytest.fixture(scope="module")
def steady():
    require_native()
    result = _run(steady_state_config(STEADY_HOPS))
    assert result.simulation.log.meta["backend"] == "compiled"
    return result


@pytest.fixture(scope="module")
def changed():
    return _run(transition_config(TRANSITION_HOPS, 1.2))


def _offenders(hops, bad):
    return [(h.index, h) for h in hops if bad(h)]


# -- section 4.1 --------------------------------------------------------------------------


def test_steady_state_completes(steady):
    assert steady.ok, steady.simulation.failure
    assert len(steady.hops) == STEADY_HOPS
    assert steady.simulation.realtime_factor > 0.0


def test_steady_state_step_lengths(steady):
    # +-5 mm: the compliant ground moves the footfall (touch-down is tangential, Ydot_F = 0,
    # so a sub-millimetre height error shifts it in time by milliseconds at Xdot_F = -1 m/s);
    # an exploration reached 1 mm at k = 1e6 N/m, so 5 mm leaves room for the controller.
    errors = {h.index: round(1e3 * (h.step_length - LAMBDA), 3) for h in steady.hops}
    bad = {k: e for k, e in errors.items() if abs(e) > 5.0}
    assert not bad, f"step length errors beyond 5 mm [mm]: {bad} (all: {errors})"


def test_steady_state_flight_velocity(steady):
    # 1 %: the paper reports a small velocity deviation that stays constant; the COG velocity
    # in flight is set at take-off by the stance tracking, on a ground that yields
    errors = {h.index: round(100 * (h.flight_velocity / NU - 1.0), 4) for h in steady.hops}
    bad = {k: e for k, e in errors.items() if abs(e) >= 1.0}
    assert not bad, f"flight velocity errors beyond 1 % [%]: {bad}"
    # < 0.1 % hop to hop after the third hop: "a small deviation that stays constant" -- a
    # drifting or oscillating gait shows up here first; the spread over those hops bounds
    # every hop-to-hop change
    later = np.array([h.flight_velocity for h in steady.hops[3:]])
    spread = (later.max() - later.min()) / NU
    assert spread < 1e-3, f"velocity varies by {100 * spread:.4f} % over hops 3..: {later}"


def test_steady_state_foot_apex(steady):
    # 3 mm of the plan's own apex: the flight is tracked by PD + feed-forward servos starting
    # from the compliant ground's take-off state; the plan's apex itself overshoots the 5 cm
    # target by ~4-5 mm (the paper's "about 5 mm"), so the target is not the reference here
    errors = {h.index: round(1e3 * (h.foot_apex - h.foot_apex_planned), 3) for h in steady.hops}
    bad = {k: e for k, e in errors.items() if abs(e) >= 3.0}
    assert not bad, f"foot apex errors beyond 3 mm [mm]: {bad}"


def test_steady_state_angular_momentum(steady):
    # 3 % of the planned mu_G in every flight: mu_G is conserved in flight, so its error is
    # the take-off error of the stance tracking, which the next flight cannot correct
    errors = {
        h.index: round(100 * (h.mu_G / h.mu_G_planned - 1.0), 3) for h in steady.hops
    }
    bad = {k: e for k, e in errors.items() if abs(e) >= 3.0}
    assert not bad, f"mu_G errors beyond 3 % [%]: {bad}"


def test_steady_state_theta3_at_touchdown(steady):
    # +-0.5 deg of 80 deg: theta3 moves at ~-0.74 rad/s (-42 deg/s) near touch-down, so the
    # bound also catches touch-downs more than ~10 ms off the plan
    for h in steady.hops:
        assert h.theta3_touchdown_planned == pytest.approx(THETA3_TD, abs=1e-12)
    errors = {h.index: round(math.degrees(h.theta3_touchdown - THETA3_TD), 4) for h in steady.hops}
    bad = {k: e for k, e in errors.items() if abs(e) > 0.5}
    assert not bad, f"theta3 at touch-down beyond +-0.5 deg [deg]: {bad}"


def test_halving_the_step_moves_footholds_less_than_1_mm(steady):
    # < 1 mm (the convergence criterion): the integrator's error must be small
    # against the 5 mm step-length tolerance. The first hops of the 20-hop run are the same
    # run as a 5-hop one (the controller differs only after the 5th touch-down).
    config = steady_state_config(HALVED_HOPS)
    halved = _run(dataclasses.replace(
        config, dt_flight=config.dt_flight / 2, dt_stance=config.dt_stance / 2
    ), steady.simulation.log.meta["backend"])
    assert halved.ok, halved.simulation.failure
    full = np.array([r.foothold for r in steady.records[:HALVED_HOPS]])
    half = np.array([r.foothold for r in halved.records[:HALVED_HOPS]])
    moved = 1e3 * np.abs(half - full).max(axis=1)
    assert moved.max() < 1.0, (
        f"footholds moved [mm] by {np.round(moved, 3)} when halving dt_flight = "
        f"{config.dt_flight:g} s, dt_stance = {config.dt_stance:g} s"
    )


# -- section 4.2 --------------------------------------------------------------------------


def test_transition_completes_with_the_new_objectives(changed):
    assert changed.ok, changed.simulation.failure
    assert len(changed.hops) == TRANSITION_HOPS
    objectives = [r.objective for r in changed.records]
    assert (objectives[0].velocity, objectives[0].step_length) == (NU, LAMBDA)
    for o in objectives[1:]:
        assert o.velocity == pytest.approx(1.2 * NU, rel=1e-15)
        assert o.step_length == pytest.approx(1.2 * LAMBDA, rel=1e-15)


def _check_new_gait(hops):
    # 0.48 +- 5 mm and 1 % of 1.2 m/s: section 4.1's tolerances at the new objectives
    bad_step = {h.index: round(1e3 * (h.step_length - 1.2 * LAMBDA), 3) for h in hops
                if abs(h.step_length - 1.2 * LAMBDA) > 0.005}
    bad_velocity = {h.index: round(100 * (h.flight_velocity / (1.2 * NU) - 1.0), 3)
                    for h in hops if abs(h.flight_velocity / (1.2 * NU) - 1.0) >= 0.01}
    assert not bad_step and not bad_velocity, (
        f"step length errors beyond 5 mm [mm]: {bad_step}; velocity beyond 1 % [%]: "
        f"{bad_velocity}"
    )


def test_transition_happens_in_one_hop(changed):
    # the first hop at the new objectives already reaches them: the stance before it
    # changes the take-off velocity, the flight lands 0.48 m on
    _check_new_gait(changed.hops[1:2])


def test_transition_then_steady_at_the_new_values(changed):
    _check_new_gait(changed.hops[2:])


# -- failures -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("label", "kwargs", "kind"),
    [
        # mu = 0.05 cannot hold the foot that lands at Xdot_F = -1 m/s: it slides on
        ("slippery ground", {"ground": dataclasses.replace(GroundParameters(), friction=0.05)},
         "slipped"),
        # 1 % of the PD gains, no feed-forward: the legs fold under the weight
        ("limp servos", {"controller": ControllerSettings(gains=TrackingGains.pure_pd(0.01))},
         "fell"),
    ],
)
def test_failed_run_stops_reports_and_keeps_its_log(tmp_path, label, kwargs, kind):
    result = _run(steady_state_config(5, **kwargs))
    failure = result.simulation.failure
    assert failure is not None, label
    assert not result.ok
    assert failure.kind == kind, str(failure)
    assert failure.reason  # a sentence with the offending values
    log = result.log
    assert len(log) > 10 and log.t[0] == 0.0
    assert log.t[-1] == pytest.approx(failure.time, abs=1e-9)  # kept up to the failure
    assert len(result.hops) < 5
    written = write_outputs(result, tmp_path)
    with np.load(tmp_path / "log.npz") as npz:
        np.testing.assert_array_equal(npz["t"], log.t, err_msg="log written in full")
        assert str(npz["failure_kind"]) == kind
        assert float(npz["failure_time"]) == pytest.approx(failure.time, abs=1e-12)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["completed"] is False
    assert summary["failure"]["kind"] == kind
    assert summary["failure"]["time"] == pytest.approx(failure.time, abs=1e-12)
    assert len(summary["hops"]) == len(result.hops)
    assert written["log"] and written["summary"]


# -- the command line ---------------------------------------------------------------------


def test_cli_run_steady_writes_every_output(tmp_path, capsys):
    out = tmp_path / "steady"
    code = main(["run", "steady", "--hops", "3", "--out", str(out), "--json", "--quiet"])
    printed = capsys.readouterr().out.strip().splitlines()
    assert code == 0
    assert len(printed) == 1  # --json: one JSON object, nothing else on stdout
    summary = json.loads(printed[0])
    assert summary == json.loads((out / "summary.json").read_text())
    assert {"settings", "hops", "completed", "failure"} <= set(summary)
    assert summary["completed"] is True and summary["settings"]["hop_count"] == 3
    assert len(summary["hops"]) == 3
    for hop in summary["hops"]:
        assert SUMMARY_HOP_KEYS <= set(hop), SUMMARY_HOP_KEYS - set(hop)
        assert hop["step_length"] == pytest.approx(LAMBDA, abs=0.05)  # a hop, in metres
    with np.load(out / "log.npz") as npz:
        assert {"t", "q", "v", "foot", "planned_foot"} <= set(npz.files)
        assert npz["t"][-1] > 3 * 0.3  # three hops of about 0.4 s
    pngs = sorted(p.stem for p in (out / "figures").glob("*.png"))
    svgs = sorted(p.stem for p in (out / "figures").glob("*.svg"))
    assert pngs and pngs == svgs, (pngs, svgs)
    html = (out / "playback.html").read_text()
    assert len(html) > 10_000 and "<html" in html.lower()


def test_cli_rejects_bad_input_in_one_line(tmp_path):
    out = tmp_path / "never"
    proc = subprocess.run(
        [sys.executable, "-m", "pinhop", "run", "steady", "--hops", "0", "--out", str(out)],
        capture_output=True, text=True, timeout=60,
    )
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--hops" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()  # nothing written for a run that never started
