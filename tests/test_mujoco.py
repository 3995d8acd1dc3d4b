"""The unchanged hopping controller hops section 4.1 in MuJoCo (``examples/mujoco_hopper.py``).

The second engine of the controller interface: MuJoCo's own contact solver, a foot with mass
on an ankle hinge, toe and heel contact spheres, on MuJoCo's default contact and on a stiff
one. Needs the ``mujoco`` extra: without it these tests skip on a developer's machine and
fail under CI (``make install`` installs the extra, so CI always runs them).
"""

from __future__ import annotations

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pinocchio as pin
import pytest
from extras import require

REPO_ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = REPO_ROOT / "examples" / "mujoco_hopper.py"
HOPS = 20
OBJECTIVE_STEP = 0.4


def _require(module: str = "mujoco") -> ModuleType:
    """Import ``module``; without it, fail under CI (it must be installed), else skip."""
    return require(module, "mujoco")


def test_missing_mujoco_fails_in_ci_and_skips_elsewhere(monkeypatch):
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="not installed"):
        _require("pinhop_no_such_engine")
    monkeypatch.delenv("CI")
    with pytest.raises(pytest.skip.Exception):
        _require("pinhop_no_such_engine")


@pytest.fixture(scope="module")
def example() -> ModuleType:
    _require()
    spec = importlib.util.spec_from_file_location("mujoco_hopper", EXAMPLE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while being built
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module", params=["default", "stiff"])
def run(request, example):
    return example.run_mujoco(request.param, HOPS)


def test_the_example_hops_section_4_1(example):
    from pinhop.control.hopping import ControllerSettings
    from pinhop.experiments.paper import PAPER_HOP, steady_state_config

    # the example runs section 4.1's hop with the controller's default settings, which is
    # what `pinhop run steady` runs
    assert example.PAPER_HOP == PAPER_HOP
    assert steady_state_config(HOPS).controller == ControllerSettings()


def test_mjcf_model_is_the_pinhop_robot_with_a_massful_foot(example):
    """MuJoCo's robot equals Pinocchio's but for the foot's COM offset along the level foot.

    The foot's mass is taken out of the lower leg as if it sat at the ankle F, so with the
    foot level the whole MuJoCo robot has Pinocchio's mass and momentum, and its COG lies
    ``m_F d / M`` ahead of Pinocchio's (d the foot's COM ahead of F), at any configuration.
    """
    import mujoco

    from pinhop.model.robot import load_robot

    robot = load_robot()
    sim = example.MujocoHopper(robot, example.CONTACTS["stiff"])
    data = robot.create_data()
    total = pin.computeTotalMass(robot.model)
    foot = sim.model.body("foot").id
    foot_mass = float(sim.model.body_mass[foot])
    offset = float(sim.model.body_ipos[foot][0])
    assert foot_mass == pytest.approx(example.FOOT_MASS_FRACTION * total, rel=1e-12)
    assert float(np.sum(sim.model.body_mass)) == pytest.approx(total, rel=1e-12)
    rng = np.random.default_rng(42)
    for _ in range(5):
        q = pin.randomConfiguration(
            robot.model, -np.ones(robot.model.nq), np.ones(robot.model.nq)
        )
        q[2:4] /= np.linalg.norm(q[2:4])
        v = rng.normal(size=robot.model.nv)
        sim.set_state(q, v)
        q_back, v_back = sim.pinocchio_state()
        np.testing.assert_allclose(q_back, q, atol=1e-14, err_msg="q round trip")
        np.testing.assert_allclose(v_back, v, atol=1e-14, err_msg="v round trip")
        pin.centerOfMass(robot.model, data, q, v)
        expected = data.com[0][:2] + np.array([foot_mass * offset / total, 0.0])
        np.testing.assert_allclose(sim.cog(), expected, atol=1e-12, err_msg="COG")
        mujoco.mj_subtreeVel(sim.model, sim.data)
        momentum = total * np.asarray(sim.data.subtree_linvel[1][:2])
        np.testing.assert_allclose(
            momentum, total * data.vcom[0][:2], atol=1e-11, err_msg="linear momentum"
        )


def test_a_foot_too_heavy_for_the_lower_leg_is_refused(example):
    from pinhop.errors import ModelError
    from pinhop.model.robot import load_robot

    # 1.5 % of the robot lumped at the ankle would need more than the lower leg's inertia
    with pytest.raises(ModelError, match="cannot be taken out of the lower leg"):
        example.build_mjcf(load_robot(), example.CONTACTS["stiff"], 0.015)
    example.build_mjcf(load_robot(), example.CONTACTS["stiff"], 0.015, foot_from_lower_leg=False)


def test_mujoco_completes_20_hops(run):
    assert run.failure is None, run.failure
    # one touch-down per flight: a foot that bounced would add touch-downs
    assert len(run.footholds) == HOPS
    assert len(run.step_lengths) == HOPS


def test_mujoco_steps_within_5_mm_after_the_first(run):
    # Issue 13's acceptance (section 4.1, the controller keeping pinhop's nominal model):
    # 5 mm, as pinhop's own simulator is held to in tests/experiments/test_paper.py. The
    # first step is left out: the robot starts at the planned take-off, and the first
    # flight lands before the foothold loop has measured anything of this engine. A
    # controller that lost the hop misses by centimetres (or falls).
    steps = np.array(run.step_lengths)
    errors = 1e3 * (steps[1:] - OBJECTIVE_STEP)
    worst = int(np.argmax(np.abs(errors)))
    assert np.abs(errors).max() < 5.0, (
        f"{run.contact} contact: step {worst + 1} is {errors[worst]:+.3f} mm off; all: "
        f"{np.round(errors, 3).tolist()}"
    )


#: Bound on the last 10 steps' errors [mm]. The stiff contact is held to issue 13's 0.5 mm
#: (measured 0.19 mm, unchanged by 1e-12 to 1e-6 m moves of the start). The default contact
#: is not, because it does not hold that reliably: there the foot is still 8-11 mm deep in
#: the floor at the planned take-off and the unloading floor sends the COG up 0.07 m/s
#: faster than planned, so each flight lands ~16 ms late, falling at 1.1 m/s on held
#: references; the hop-to-hop map is then sensitive at the 0.5 mm level: the last 10 of this
#: run are within 0.41 mm, but 0.27-0.52 mm when the start moves by +-1e-12 m, up to 1.4 mm
#: over 40 hops and 1.5 mm with 3 mm contact spheres (README, "The controller on MuJoCo").
#: 2 mm still catches a lost foothold loop (steps then stay millimetres off).
LAST_10_BOUND_MM = {"stiff": 0.5, "default": 2.0}


def test_mujoco_last_10_steps(run):
    # Issue 13's acceptance: once the foothold loop has settled (it removes a constant
    # bias by ~70 % per hop), the last 10 steps within 0.5 mm of 0.4 m; see
    # LAST_10_BOUND_MM for the default contact.
    steps = np.array(run.step_lengths)
    errors = 1e3 * (steps[-10:] - OBJECTIVE_STEP)
    assert np.abs(errors).max() < LAST_10_BOUND_MM[run.contact], (
        f"{run.contact} contact: last 10 steps off by {np.round(errors, 3).tolist()} mm"
    )


@pytest.mark.parametrize("contact", ["default", "stiff"])
def test_mujoco_with_the_combined_profile_meets_issue_13(example, contact):
    # Issue 13's acceptance with its one robust profile, pinhop.control.robust.
    # combined_settings(): 20 hops, every step within 5 mm of 0.4 m after the first, the
    # last 10 within 0.5 mm, on both contacts. MuJoCo's default contact is soft: each
    # take-off sends the COG up 0.06 - 0.10 m/s faster than planned, and every flight
    # landed 17 - 18 ms late (hop 2 14.7 mm short, the last 10 up to 1.3 mm off); the
    # profile's take-off check replans each such flight to its own foothold from the state
    # averaged over its first 40 ms. Measured: default 0.58 mm after the first, last 10
    # 0.07 mm (every flight from hop 1 replanned once); stiff 0.42 / 0.34 mm (none).
    from pinhop.control.robust import combined_settings

    result = example.run_mujoco(contact, HOPS, settings=combined_settings())
    assert result.failure is None, result.failure
    errors = 1e3 * (np.array(result.step_lengths) - OBJECTIVE_STEP)
    assert len(errors) == HOPS
    assert np.abs(errors[1:]).max() < 5.0, np.round(errors, 3).tolist()
    assert np.abs(errors[-10:]).max() < 0.5, np.round(errors[-10:], 3).tolist()


def test_mujoco_foot_stays_flat_and_the_body_upright(run):
    # The foot stands flat in stance (the controller's ZMP truncation keeps the centre of
    # pressure between heel and toe; a tipping foot would turn by tens of degrees), and the
    # body meets each touch-down near its planned 80 deg (pinhop's own ground: within
    # 0.5 deg). The soft default contact lets the foot rock and the body lose 2-3 deg.
    limit_tilt, limit_theta3 = (3.0, 4.0) if run.contact == "default" else (0.5, 0.5)
    assert math.degrees(run.max_foot_tilt) < limit_tilt
    for k, theta3 in enumerate(run.theta3_touchdown):
        assert abs(math.degrees(theta3) - 80.0) < limit_theta3, f"hop {k}: {theta3}"


def test_mujoco_foot_lands_level(run):
    # The adapter's servo holds the massful foot level in flight, as the controller's plan
    # (a massless, flat foot) assumes. 0.25 deg tilts the 0.2 m foot by 0.9 mm from toe to
    # heel; measured: 0.11 deg (stiff, the landing meets the leg's stop at T_fl), 0.001 deg
    # later on the default contact. A 150 rad/s servo lagged 0.7 deg toe-down, and the toe
    # landed 15 ms early and 10 mm long.
    for k, tilt in enumerate(run.foot_tilt_touchdown):
        assert abs(math.degrees(tilt)) < 0.25, f"hop {k}: foot tilted {math.degrees(tilt):.3f} deg"


# Runs the example as a script and lists the pinhop modules it loaded.
_WRAPPER = """
import runpy, sys
path = sys.argv[1]
sys.argv = [path, "--contact", "stiff", "--hops", "2", "--json"]
code = 0
try:
    runpy.run_path(path, run_name="__main__")
except SystemExit as exc:
    code = exc.code
print("MODULES " + " ".join(sorted(m for m in sys.modules if m.startswith("pinhop"))))
sys.exit(code)
"""


def test_the_script_prints_steps_and_never_imports_the_simulator(example):
    proc = subprocess.run(
        [sys.executable, "-c", _WRAPPER, str(EXAMPLE)],
        capture_output=True,
        text=True,
        cwd=REPO_ROOT,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = proc.stdout.strip().splitlines()
    modules = lines[-1].split()[1:]
    summary = json.loads(lines[-2])["stiff"]
    assert summary["failure"] is None
    printed = [line for line in lines if line.startswith("hop ")]
    assert len(printed) == len(summary["step_lengths"]) == 2
    for line, step in zip(printed, summary["step_lengths"], strict=True):
        assert f"{1e3 * step:8.3f} mm" in line
    assert "pinhop.control.hopping" in modules
    assert not [m for m in modules if m.startswith("pinhop.sim")], modules
