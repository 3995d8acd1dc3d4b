"""The wheels: the core carries the URDF inside the package, and an installed copy loads it.

Builds the wheel from this checkout, installs it into a bare target directory, and
loads the URDF from there in a fresh interpreter whose working directory is neither the
checkout nor the install, so only ``pinhop.paths`` (resolving from ``__file__``) can find it.
The core wheel holds no top-level name but ``pinhop`` (the visualisation is its own
distribution, ``pinhop-viz`` in ``viz/``, import name ``pinhop_viz``), does not require
meshcat or matplotlib, and its CLI plans and runs with both of them unimportable.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pinocchio as pin

import pinhop.native
from pinhop.native.build import FASTLOOP, KERNELS
from pinhop.sim import native

WHEEL_URDF = "pinhop/data/planar_hopper.urdf"

# Runs inside the installed copy; prints what it found as JSON for the parent to compare.
_PROBE = textwrap.dedent(
    """
    import json, sys
    import pinocchio
    import pinhop.paths

    path = pinhop.paths.urdf_path()
    model = pinocchio.buildModelFromUrdf(str(path), pinocchio.JointModelPlanar())
    print(json.dumps({
        "urdf": str(path),
        "pinhop_paths": pinhop.paths.__file__,
        "nq": model.nq,
        "nv": model.nv,
        "joints": [str(name) for name in model.names],
        "mass": sum(inertia.mass for inertia in model.inertias),
        "native": __import__("pinhop.sim.native").sim.native.unavailable_reason(),
        "native_file": __import__("pinhop.sim.native").sim.native.__file__,
        "kernels": __import__("pinhop.native").native.unavailable_reason(),
        "kernels_file": __import__("pinhop.native").native.__file__,
    }))
    """
)


def _run(
    cmd: list[str], cwd: Path | None = None, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=cwd, env=env)
    assert result.returncode == 0, (
        f"{' '.join(cmd)} exited {result.returncode}\n"
        f"stdout:\n{result.stdout}\nstderr:\n{result.stderr}"
    )
    return result


def _top_level_names(names: list[str]) -> set[str]:
    """Top-level import names of a wheel (its ``*.dist-info`` folder left out)."""
    tops = {name.split("/", 1)[0] for name in names}
    return {top.removesuffix(".py") for top in tops if not top.endswith(".dist-info")}


def _metadata(wheel: zipfile.ZipFile, field: str) -> list[str]:
    """Values of one field of the wheel's METADATA (e.g. ``Requires-Dist``)."""
    meta = next(n for n in wheel.namelist() if n.endswith(".dist-info/METADATA"))
    prefix = f"{field}: "
    return [
        line[len(prefix):] for line in wheel.read(meta).decode().splitlines()
        if line.startswith(prefix)
    ]


def test_wheel_ships_urdf_and_installed_copy_loads_it(repo_root: Path, tmp_path: Path) -> None:
    wheel_dir = tmp_path / "wheel"
    target = tmp_path / "site"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()

    pip = [sys.executable, "-m", "pip"]
    env = dict(os.environ)
    if native.available() and pinhop.native.use_kernels():
        # the checkout's libraries are of these very sources: the wheel takes copies instead
        # of compiling them again (30 s); `make install` compiles them in CI
        env["PINHOP_NATIVE_PREBUILT"] = str(repo_root)
        env["PINHOP_REQUIRE_NATIVE"] = "1"
    _run([*pip, "wheel", "--no-deps", "-w", str(wheel_dir), str(repo_root)], env=env)
    wheels = sorted(wheel_dir.glob("pinhop-*.whl"))
    assert len(wheels) == 1, f"expected one pinhop wheel, found {wheels}"

    source_urdf = repo_root / "urdf" / "planar_hopper.urdf"
    with zipfile.ZipFile(wheels[0]) as wheel:
        names = wheel.namelist()
        assert WHEEL_URDF in names, f"{WHEEL_URDF} missing from wheel; it holds {names}"
        assert "pinhop/paths.py" in names, f"pinhop/paths.py missing from wheel; it holds {names}"
        courses = {n for n in names if n.startswith("pinhop/data/courses/")}  # issue 14
        assert "pinhop/data/courses/stairs_up.toml" in courses, f"no built-in courses: {names}"
        if native.available():
            for library in (FASTLOOP, KERNELS):
                member = f"pinhop/{library.package}/{library.file_name}"
                assert member in names, f"{member} missing from the wheel"
            pure = wheels[0].name.endswith("-none-any.whl")
            assert not pure, "a wheel with a compiled library is tagged pure"
        assert wheel.read(WHEEL_URDF) == source_urdf.read_bytes(), (
            "the URDF in the wheel differs from urdf/planar_hopper.urdf"
        )
        assert _top_level_names(names) == {"pinhop"}, (
            f"the core wheel installs top-level names {sorted(_top_level_names(names))}"
        )
        required = _metadata(wheel, "Requires-Dist")
        runtime = [r for r in required if "extra ==" not in r]
        for package in ("meshcat", "matplotlib", "example-robot-data", "example_robot_data"):
            assert not any(r.startswith(package) for r in runtime), (
                f"the core requires {package}: {runtime}"
            )
        points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
        registered = wheel.read(points).decode()
        assert "pinhop.outputs" not in registered and "pinhop.maps" not in registered, (
            "the core wheel registers output writers; they belong to pinhop-viz"
        )

    _run([*pip, "install", "--no-deps", "--target", str(target), str(wheels[0])])

    probe = _run(
        [sys.executable, "-c", _PROBE],
        cwd=elsewhere,
        env={**os.environ, "PYTHONPATH": str(target)},
    )
    found = json.loads(probe.stdout.strip().splitlines()[-1])

    assert found["pinhop_paths"].startswith(str(target)), (
        f"pinhop imported from {found['pinhop_paths']}, not from the install at {target}"
    )
    assert found["urdf"].startswith(str(target)), (
        f"URDF resolved to {found['urdf']}, not inside the install at {target}"
    )
    # Planar floating base (x, z, cos, sin) plus hip and knee.
    assert (found["nq"], found["nv"]) == (6, 5), f"nq, nv = {found['nq']}, {found['nv']}"

    # The installed copy describes the same robot as the checkout's URDF.
    reference = pin.buildModelFromUrdf(str(source_urdf), pin.JointModelPlanar())
    assert found["joints"] == [str(name) for name in reference.names]
    source_mass = sum(inertia.mass for inertia in reference.inertias)
    assert abs(found["mass"] - source_mass) <= 1e-12, (
        f"installed mass {found['mass']} != source mass {source_mass}"
    )
    if native.available():
        # the wheel's compiled backend loads from the install (not from the checkout)
        assert found["native"] is None, found["native"]
        assert found["native_file"].startswith(str(target)), found["native_file"]
        assert found["kernels"] is None, found["kernels"]
        assert found["kernels_file"].startswith(str(target)), found["kernels_file"]


# Runs the installed core's CLI with the visualisation's dependencies made unimportable.
_CORE_CLI = textwrap.dedent(
    """
    import sys
    for name in ("meshcat", "matplotlib", "pinhop_viz", "viz"):
        sys.modules[name] = None  # import raises ImportError
    from pinhop.cli import main
    sys.exit(main(sys.argv[1:]))
    """
)


def test_core_cli_plans_and_runs_without_the_visualisation(tmp_path: Path) -> None:
    """``pinhop plan`` and ``pinhop run --no-viz`` need neither meshcat nor matplotlib."""
    plan = _run([sys.executable, "-c", _CORE_CLI, "plan", "--json"], cwd=tmp_path)
    assert json.loads(plan.stdout)["T_fl"] > 0.0, plan.stdout
    out = tmp_path / "run"
    _run(
        [sys.executable, "-c", _CORE_CLI, "run", "steady", "--hops", "2", "--no-viz",
         "--quiet", "--out", str(out)],
        cwd=tmp_path,
    )
    assert (out / "summary.json").is_file() and (out / "log.npz").is_file()


def test_viz_wheel_holds_pinhop_viz_and_its_entry_points(repo_root: Path, tmp_path: Path) -> None:
    """pinhop-viz: one top-level name, meshcat and matplotlib required, writers registered."""
    wheel_dir = tmp_path / "wheel"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", str(wheel_dir),
          str(repo_root / "viz")])
    wheels = sorted(wheel_dir.glob("pinhop_viz-*.whl"))
    assert len(wheels) == 1, f"expected one pinhop_viz wheel, found {wheels}"
    with zipfile.ZipFile(wheels[0]) as wheel:
        names = wheel.namelist()
        assert _top_level_names(names) == {"pinhop_viz"}, sorted(_top_level_names(names))
        required = " ".join(_metadata(wheel, "Requires-Dist"))
        for package in ("pinhop", "meshcat", "matplotlib"):
            assert package in required, f"pinhop-viz does not require {package}: {required}"
        points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
        text = wheel.read(points).decode()
    assert "[pinhop.outputs]" in text, text
    assert "pinhop_viz.outputs:write_run_figures" in text, text
    assert "pinhop_viz.outputs:write_run_playback" in text, text
    assert "[pinhop.maps]" in text and "pinhop_viz.maps:write_map" in text, text
