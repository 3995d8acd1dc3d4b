"""The examples run headless and do what they claim.

``examples/foreign_loop.py`` is the decoupling proof of the controller interface: a loop that
is not pinhop's simulator (solve_ivp over Pinocchio on a rigid ground) drives the hopping
controller through Observation / JointCommand only and must hop section 4.1.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = REPO_ROOT / "examples" / "foreign_loop.py"
HOPS = 3

# Runs the example as a script, then lists every pinhop module the run loaded (transitive
# imports included), so the test sees whether anything reached pinhop.sim.
_WRAPPER = """
import runpy, sys
path = sys.argv[1]
sys.argv = [path, "--hops", sys.argv[2], "--json"]
code = 0
try:
    runpy.run_path(path, run_name="__main__")
except SystemExit as exc:
    code = exc.code
print("MODULES " + " ".join(sorted(m for m in sys.modules if m.startswith("pinhop"))))
sys.exit(code)
"""


@pytest.fixture(scope="module")
def foreign_run() -> tuple[subprocess.CompletedProcess, dict, list[str]]:
    proc = subprocess.run(
        [sys.executable, "-c", _WRAPPER, str(EXAMPLE), str(HOPS)],
        capture_output=True,
        text=True,
        cwd=REPO_ROOT,
        timeout=120,
    )
    lines = proc.stdout.strip().splitlines()
    assert lines and lines[-1].startswith("MODULES"), (proc.stdout, proc.stderr)
    modules = lines[-1].split()[1:]
    summary = json.loads(lines[-2])
    return proc, summary, modules


def test_foreign_loop_completes(foreign_run):
    proc, summary, _ = foreign_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert summary["failure"] is None
    # one touch-down per flight: a take-off that chattered (the foot falling back right
    # after lift-off) would add touch-downs the controller never accepts
    assert len(summary["step_lengths"]) == HOPS, summary


def test_foreign_loop_hops_section_4_1(foreign_run):
    _, summary, _ = foreign_run
    # 12 mm: this loop's ground is rigid, and the converged plan's foot (Ydot_F = 0 and
    # Yddot_F = -2g at touch-down, so touch-down is a local maximum of its height) first
    # meets y = 0 about 10 ms before T_fl, 9 mm past the target, while moving back at 1 m/s;
    # a rigid ground catches it there. The rest is tracking with a 1 ms zero-order hold of
    # the feed-forward torque. A loop that lost the hop misses by decimetres.
    for k, step in enumerate(summary["step_lengths"]):
        assert abs(step - 0.4) < 0.012, f"hop {k}: step length {step:.5f} m"
    for k, th3 in enumerate(summary["theta3_touchdown"]):
        # 1 deg: the same early contact meets theta3 ~0.5 deg before its planned 80 deg
        # (theta3dot ~ -0.74 rad/s); losing the body attitude would be tens of degrees off
        assert abs(math.degrees(th3) - 80.0) < 1.0, f"hop {k}: theta3 {math.degrees(th3):.3f}"


def test_foreign_loop_never_imports_the_simulator(foreign_run):
    _, _, modules = foreign_run
    assert "pinhop.control.hopping" in modules  # the controller really ran
    assert not [m for m in modules if m.startswith("pinhop.sim")], modules


def test_foreign_loop_prints_steps_and_theta3(foreign_run):
    proc, summary, _ = foreign_run
    printed = [line for line in proc.stdout.splitlines() if line.startswith("hop ")]
    assert len(printed) == HOPS
    for line, step in zip(printed, summary["step_lengths"], strict=True):
        assert f"{1e3 * step:7.2f} mm" in line and "theta3 at touch-down" in line
