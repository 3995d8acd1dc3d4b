"""The wheel carries the URDF inside the package, and an installed copy loads it.

Builds the wheel from this checkout, installs it into a bare target directory, and
loads the URDF from there in a fresh interpreter whose working directory is neither the
checkout nor the install, so only ``pinhop.paths`` (resolving from ``__file__``) can find it.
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

from pinhop.sim import native
from pinhop.sim.native.build import LIBRARY_NAME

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


def test_wheel_ships_urdf_and_installed_copy_loads_it(repo_root: Path, tmp_path: Path) -> None:
    wheel_dir = tmp_path / "wheel"
    target = tmp_path / "site"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()

    pip = [sys.executable, "-m", "pip"]
    env = dict(os.environ)
    built = repo_root / "pinhop" / "sim" / "native" / LIBRARY_NAME
    if native.available():
        # the checkout's library is of this very source: the wheel takes a copy instead of
        # compiling it again (30 s); `make install` compiles it in CI
        env["PINHOP_NATIVE_PREBUILT"] = str(built)
        env["PINHOP_REQUIRE_NATIVE"] = "1"
    _run([*pip, "wheel", "--no-deps", "-w", str(wheel_dir), str(repo_root)], env=env)
    wheels = sorted(wheel_dir.glob("pinhop-*.whl"))
    assert len(wheels) == 1, f"expected one pinhop wheel, found {wheels}"

    source_urdf = repo_root / "urdf" / "planar_hopper.urdf"
    with zipfile.ZipFile(wheels[0]) as wheel:
        names = wheel.namelist()
        assert WHEEL_URDF in names, f"{WHEEL_URDF} missing from wheel; it holds {names}"
        assert "pinhop/paths.py" in names, f"pinhop/paths.py missing from wheel; it holds {names}"
        library = f"pinhop/sim/native/{LIBRARY_NAME}"
        if native.available():
            assert library in names, f"{library} missing from the wheel"
            pure = wheels[0].name.endswith("-none-any.whl")
            assert not pure, "a wheel with a compiled library is tagged pure"
        assert wheel.read(WHEEL_URDF) == source_urdf.read_bytes(), (
            "the URDF in the wheel differs from urdf/planar_hopper.urdf"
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
