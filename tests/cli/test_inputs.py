"""Every input is checked before any work, with one line naming it (issue 11)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from pinhop.cli import build_parser, join_negative_values, main
from pinhop.cli.run import estimate_wall_time
from pinhop.errors import ModelError
from pinhop.experiments.paper import steady_state_config
from pinhop.model.robot import load_robot
from pinhop.paths import urdf_path


def _error(capsys, argv: list[str]) -> str:
    """The one stderr line of a refused command (exit status 2)."""
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    assert code == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    return lines[0]


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--hops", "0"], "--hops: must be >= 1, got 0"),
        (["--hops", "100001"], "--hops: must be <= 100000"),
        (["--hops", "1e12"], "--hops: must be <= 100000"),
        (["--hops", "2.5"], "--hops: must be a whole number"),
        (["--hops", "many"], "--hops: 'many' is not a number"),
        (["--gain-scale", "0"], "--gain-scale: must be > 0"),
        (["--gain-scale", "nan"], "--gain-scale: must be a finite number"),
        (["--stiffness", "10"], "--stiffness: must be >= 1000"),
        (["--friction", "-0.5"], "--friction: must be > 0"),
        (["--friction", "inf"], "--friction: must be a finite number"),
        (["--dt-flight", "1e-9"], "--dt-flight: must be >= 1e-06"),
        (["--dt-stance", "0.5"], "--dt-stance: must be <= 0.01"),
        (["--max-wall-time", "-1"], "--max-wall-time: must be >= 0"),
    ],
)
def test_run_flags_are_range_checked(tmp_path, capsys, flags, message):
    out = tmp_path / "never"
    line = _error(capsys, ["run", "steady", "--out", str(out), *flags])
    assert line.startswith("pinhop run: error: ") and message in line, line
    assert not out.exists()


def test_run_ranges_are_in_the_help(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for shown in ("1 to 100000", "(0, 100]", "1000 to 1e+09", "(0, 5]", "1e-06 to 0.01",
                  "--max-wall-time"):
        assert shown in text, shown


@pytest.mark.parametrize("out", ["", "  "])
def test_run_refuses_an_empty_output_folder(capsys, out):
    assert "--out must name a folder" in _error(capsys, ["run", "steady", "--out", out])


def test_run_refuses_a_file_as_output_folder(tmp_path, capsys):
    path = tmp_path / "file"
    path.write_text("x")
    assert "exists and is not a folder" in _error(capsys, ["run", "steady", "--out", str(path)])


def test_run_refuses_a_folder_it_cannot_write(capsys):
    line = _error(capsys, ["run", "steady", "--out", "/proc/pinhop-out"])
    assert "--out /proc/pinhop-out: cannot write into the folder" in line


def test_transition_needs_two_hops(tmp_path, capsys):
    line = _error(capsys, ["run", "transition", "--hops", "1", "--out", str(tmp_path)])
    assert "at least 2 for transition" in line


def test_a_run_estimated_too_long_is_refused_unless_the_limit_is_lifted(tmp_path, capsys):
    config = steady_state_config(20)
    estimate = estimate_wall_time(config, "auto")
    assert 0.05 < estimate < 5.0  # 20 hops take 0.1-0.3 s on the compiled loop
    assert estimate_wall_time(config, "python") > 5 * estimate  # ~35 us per step, not 1.6
    slow = steady_state_config(20, dt_flight=1e-6, dt_stance=1e-6)
    assert estimate_wall_time(slow, "auto") > 100 * estimate  # the steps count
    out = tmp_path / "run"
    line = _error(capsys, ["run", "steady", "--hops", "2", "--out", str(out),
                           "--max-wall-time", "0.001"])
    assert re.search(r"would take about \d+ s .* more than --max-wall-time 0.001 s", line), line
    assert not out.exists()  # refused before the folder was made
    assert main(["run", "steady", "--hops", "2", "--out", str(out), "--no-viz", "--quiet",
                 "--json", "--max-wall-time", "0"]) == 0  # 0 lifts the limit
    assert json.loads(capsys.readouterr().out)["completed"] is True


# -- values starting with a minus sign ------------------------------------------------------


def test_values_with_a_minus_sign_work_as_the_help_shows(capsys):
    assert "(default -1,0)" in " ".join(
        build_parser()._subparsers._group_actions[0].choices["plan"].format_help().split()
    )
    assert main(["plan", "--foot-velocity", "-1,0", "--json"]) == 0
    spaced = json.loads(capsys.readouterr().out)
    assert main(["plan", "--foot-velocity=-1,0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == spaced
    assert main(["plan", "--kick", "-1,0,0,2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["T_fl"] == pytest.approx(spaced["T_fl"])
    assert main(["plan", "--takeoff", "42,-9.5,90", "--step-height", "-0.01", "--json"]) == 0


def test_joining_leaves_other_tokens_alone():
    parser = build_parser()
    argv = ["plan", "--kick", "-1,0,0,2", "--json", "--takeoff=-1,2,3", "--", "-1"]
    assert join_negative_values(parser, argv) == [
        "plan", "--kick=-1,0,0,2", "--json", "--takeoff=-1,2,3", "--", "-1"]
    # an option after a value flag is still an option
    assert join_negative_values(parser, ["plan", "--velocity", "--json"]) == [
        "plan", "--velocity", "--json"]


def test_a_negative_value_after_a_flag_through_the_real_command_line():
    proc = subprocess.run([sys.executable, "-m", "pinhop", "plan", "--foot-velocity", "-1,0",
                           "--json"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["T_fl"] == pytest.approx(0.2, abs=1e-6)


# -- files ----------------------------------------------------------------------------------


def test_a_toml_file_that_is_not_utf8_is_refused(tmp_path, capsys):
    path = tmp_path / "hop.toml"
    path.write_bytes("velocity = 1.0\n# caf\xe9\n".encode("latin-1"))
    line = _error(capsys, ["plan", "--toml", str(path)])
    assert f"TOML file {path} is not UTF-8 text (byte 0xe9 at offset" in line


@pytest.mark.parametrize(
    ("target", "message"),
    [
        ("{tmp}", "is a folder"),
        ("{tmp}/", "is a folder"),
        ("{tmp}/missing/robot.urdf", "does not exist (it is not created)"),
        ("/proc/robot.urdf", "cannot write into the folder /proc"),
        ("", "must name a file"),
    ],
)
def test_calibrate_write_urdf_is_checked_before_the_fit(tmp_path, capsys, target, message):
    line = _error(capsys, ["calibrate", "--write-urdf", target.format(tmp=tmp_path)])
    assert line.startswith("pinhop calibrate: error: --write-urdf") and message in line, line
    assert not (tmp_path / "missing").exists()


def _variant(tmp_path: Path, old: str, new: str) -> Path:
    text = urdf_path().read_text()
    assert old in text
    path = tmp_path / "variant.urdf"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('<mass value="1.781"', '<mass value="abc"',
         "<link name='lower_leg'> <inertial> <mass> value=\"abc\" must be 1 finite number"),
        ('<joint name="knee" type="revolute">', '<joint name="knee" type="prismatic">',
         "<joint name='knee'> is prismatic, the model needs it revolute"),
        ('<joint name="knee" type="revolute">', '<joint name="knee" type="continuous">',
         "<joint name='knee'> is continuous"),
        ('<axis xyz="0 0 1"/>', '<axis xyz="1 0 0"/>',
         "<joint name='knee'> <axis xyz=\"1 0 0\"> must be \"0 0 1\""),
        ('<joint name="foot_joint" type="fixed">', '<joint name="foot_joint" type="revolute">',
         "<joint name='foot_joint'> is revolute; pinhop's model has only"),
    ],
)
def test_the_urdf_loader_refuses_what_the_model_does_not_support(tmp_path, capfd, old, new,
                                                                 message):
    path = _variant(tmp_path, old, new)
    with pytest.raises(ModelError) as info:
        load_robot(path)
    assert message in str(info.value) and "\n" not in str(info.value), info.value
    assert capfd.readouterr().err == ""  # urdfdom printed nothing: it never saw the file
    assert main(["info", "--urdf", str(path)]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_a_urdf_that_is_not_utf8_is_refused(tmp_path):
    path = tmp_path / "latin.urdf"
    path.write_bytes(urdf_path().read_text().replace("planar", "pl\xe4nar", 1).encode("latin-1"))
    with pytest.raises(ModelError, match="is not UTF-8 text"):
        load_robot(path)


def test_no_temporary_probe_is_left(tmp_path):
    assert main(["run", "steady", "--hops", "1", "--out", str(tmp_path), "--no-viz",
                 "--quiet", "--json"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.npz", "summary.json"]
    assert os.access(tmp_path / "summary.json", os.R_OK)
