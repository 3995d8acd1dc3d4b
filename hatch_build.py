"""Wheel build hook: compile pinhop's native inner loop (pinhop/sim/native/src/).

Runs inside ``pip install`` (hatchling's custom build hook). The compiler logic lives in
``pinhop/sim/native/build.py``, loaded by path (pinhop itself is not importable here).

* A regular wheel carries the compiled library and is tagged for this platform.
* An editable install (``pip install -e .``, what ``make install`` does) writes the library
  next to its source in the checkout, where the editable package imports it from.
* The build generates the C++ header of the boundary from ``pinhop/sim/native/layout.py``
  into its temporary build directory (never into the checkout).
* Without a C++17 compiler or the headers the build goes on without the library (pinhop
  then cannot simulate: ``Simulator.run`` says why) unless ``PINHOP_REQUIRE_NATIVE=1``,
  which makes it an error (``.ci/run`` sets it).
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
import tempfile
from pathlib import Path

from hatchling.builders.hooks.plugin.interface import BuildHookInterface


def _builder(root: Path):  # noqa: ANN202 - a module object
    path = root / "pinhop" / "sim" / "native" / "build.py"
    spec = importlib.util.spec_from_file_location("_pinhop_native_build", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class NativeBuildHook(BuildHookInterface):
    """Compile the native library into the wheel (or into the checkout when editable)."""

    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict) -> None:
        """Build the library before hatchling collects the wheel's files."""
        if self.target_name != "wheel":
            return
        root = Path(self.root)
        builder = _builder(root)
        required = os.environ.get("PINHOP_REQUIRE_NATIVE", "") not in ("", "0")
        if version == "editable":
            target = root / "pinhop" / "sim" / "native" / builder.LIBRARY_NAME
        else:
            self._tmp = tempfile.mkdtemp(prefix="pinhop-native-")
            target = Path(self._tmp) / builder.LIBRARY_NAME
        print("pinhop: compiling the native inner loop (about 30 s)...", file=sys.stderr)
        try:
            builder.build(target)
        except builder.NativeBuildError as exc:
            if required:
                raise
            print(
                f"pinhop: WARNING: the compiled physics step was not built ({exc}); pinhop "
                "will not simulate until it is (python -m pinhop.sim.native.build)",
                file=sys.stderr,
            )
            return
        build_data["pure_python"] = False
        build_data["infer_tag"] = True
        if version != "editable":
            build_data["force_include"][str(target)] = (
                f"pinhop/sim/native/{builder.LIBRARY_NAME}"
            )

    def finalize(self, version: str, build_data: dict, artifact_path: str) -> None:
        """Remove the temporary build directory once the wheel holds the library."""
        tmp = getattr(self, "_tmp", None)
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
