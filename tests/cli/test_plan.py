"""``pinhop plan``: flags or TOML in, a table or one JSON object out, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from pinhop.cli import main
from pinhop.model.coordinates import Shape
from pinhop.model.robot import load_robot
from pinhop.planning.flight import (
    Clearance,
    FlightSettings,
    FootMotion,
    HopObjective,
    KickFactors,
    plan_flight,
)

REQUIRED_KEYS = {
    "T_fl", "Ydot_G_to", "hop_height", "mu_G", "theta3dot_td", "passes", "residual",
    "K12", "K23", "foot_apex", "foot_min",
}


def _json(capsys, argv):
    assert main(["plan", *argv, "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1, out
    return json.loads(out[0])


def test_default_is_section_4_1(capsys):
    got = _json(capsys, ["--update", "paper"])
    assert REQUIRED_KEYS <= set(got)
    robot = load_robot()
    plan = plan_flight(
        robot, HopObjective(1.0, 0.4, 0.0), Shape.from_degrees(42, -9.5, 90),
        Shape.from_degrees(44, -42.5, 80), settings=FlightSettings(update="paper"),
    )
    for key in REQUIRED_KEYS:
        assert got[key] == pytest.approx(getattr(plan, key), rel=1e-12, abs=1e-15), key
    assert got["passes"] == 2
    assert abs(got["theta3dot_td"] + 0.74) < 0.005  # the paper's n = 2 figure


def test_flags_reach_the_planner(capsys):
    got = _json(capsys, [
        "--velocity", "1.1", "--step-length", "0.42", "--step-height", "0.02",
        "--takeoff", "43,-9,90", "--touchdown", "45,-41,81", "--takeoff-foot", "1.5,0.1",
        "--foot-velocity=-0.8,0", "--foot-acceleration", "0,-15", "--clearance", "0.06",
        "--clearance-time", "apex", "--tolerance", "1e-8", "--passes", "12",
        "--zeta3-star", "previous",
    ])
    plan = plan_flight(
        load_robot(), HopObjective(1.1, 0.42, 0.02), Shape.from_degrees(43, -9, 90),
        Shape.from_degrees(45, -41, 81), foot_motion=FootMotion(-0.8, 0.0, 0.0, -15.0),
        clearance=Clearance(0.06, "apex"),
        settings=FlightSettings(tolerance=1e-8, max_passes=12, zeta3_star="previous"),
        takeoff_foot=(1.5, 0.1),
    )
    assert got["mu_G"] == pytest.approx(plan.mu_G, rel=1e-12)
    assert got["foot_apex"] == pytest.approx(plan.foot_apex, rel=1e-12)
    assert abs(got["residual"]) < 1e-8


def test_toml_file_and_override(capsys, tmp_path):
    path = tmp_path / "hop.toml"
    path.write_text(
        'velocity = 1.2\nstep_length = 0.48\ntakeoff = [42, -9.5, 90]\n'
        'kick = [-1, 0, 0, 2]\nupdate = "paper"\npasses = 3\n'
    )
    got = _json(capsys, ["--toml", str(path), "--step-height", "0.01"])
    plan = plan_flight(
        load_robot(), HopObjective(1.2, 0.48, 0.01), Shape.from_degrees(42, -9.5, 90),
        Shape.from_degrees(44, -42.5, 80), foot_motion=KickFactors(-1, 0, 0, 2),
        settings=FlightSettings(update="paper", max_passes=3),
    )
    assert got["passes"] == 3
    assert got["mu_G"] == pytest.approx(plan.mu_G, rel=1e-12)


def test_table_output(capsys):
    assert main(["plan"]) == 0
    out = capsys.readouterr().out
    for word in ("T_fl", "mu_G", "K12", "foot_apex", "residual"):
        assert word in out
    assert "64." in out  # K12 in degrees


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--velocity", "0"], "velocity: 0 is outside (0, 1e+10]"),
        (["--velocity", "1e12"], "velocity: 1e+12 is outside (0, 1e+10]"),
        (["--velocity", "-1"], "velocity: -1 is outside"),  # a negative value, as typed
        (["--velocity", "fast"], "not a number"),
        (["--takeoff", "42,-9.5"], "needs 3"),
        (["--update", "newton"], "update must be one of"),
        (["--passes", "1.5"], "positive integer"),
        (["--clearance", "0.5"], "no real solution"),
        (["--clearance-time", "later"], "clearance_time"),
        (["--step-length=-0.3"], "step_length: -0.3 is outside (0, 5]"),
        (["--step-length", "0.05"], "not ahead of the take-off COG"),
        (["--kick", "-1,0,0,200"], "kick: 200 is outside [-100, 100]"),
        (["--passes", "5000"], "passes: 5000 is outside [1, 1000]"),
        (["--clearance-time", "1.5"], "fraction of T_fl in (0, 1)"),
        (["--kick=-1,0,0,2", "--foot-velocity=-1,0"], "not both"),
        (["--toml", "/nonexistent/hop.toml"], "cannot read"),
    ],
)
def test_bad_input_is_one_line(capsys, argv, message):
    assert main(["plan", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert err[0].startswith("pinhop plan: error:")


def test_bad_toml_key(capsys, tmp_path):
    path = tmp_path / "hop.toml"
    path.write_text("speed = 1.0\n")
    assert main(["plan", "--toml", str(path)]) == 2
    err = capsys.readouterr().err
    assert "unknown key(s) speed" in err and err.count("\n") == 1


def test_console_entry_point_has_no_traceback():
    proc = subprocess.run(
        [sys.executable, "-m", "pinhop", "plan", "--velocity", "-1"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
