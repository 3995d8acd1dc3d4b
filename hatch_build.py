"""Wheel build hook: compile pinhop's native libraries (see pinhop/native/build.py).

Runs inside ``pip install`` (hatchling's custom build hook). The compiler logic lives in
``pinhop/native/build.py``, loaded by path (pinhop itself is not importable here). Two
libraries: the simulator's physics step (``pinhop/sim/native/src``) and the planning
kernels (``pinhop/native/src``).

* A regular wheel carries the compiled libraries and is tagged for this platform.
* An editable install (``pip install -e .``, what ``make install`` does) writes each
  library next to its package in the checkout, where the editable package imports it from.
* The build generates the C++ header of the simulator's boundary from
  ``pinhop/sim/native/layout.py`` into its temporary build directory (never into the
  checkout).
* Without a C++17 compiler or the headers the build goes on without the library (pinhop
  then cannot simulate: ``Simulator.run`` says why; without the kernels it plans in Python,
  slower) unless ``PINHOP_REQUIRE_NATIVE=1``, which makes it an error (``.ci/run`` sets it).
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
    path = root / "pinhop" / "native" / "build.py"
    spec = importlib.util.spec_from_file_location("_pinhop_native_build", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


class NativeBuildHook(BuildHookInterface):
    """Compile the native libraries into the wheel (or into the checkout when editable)."""

    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict) -> None:
        """Build the libraries before hatchling collects the wheel's files."""
        if self.target_name != "wheel":
            return
        root = Path(self.root)
        builder = _builder(root)
        required = os.environ.get("PINHOP_REQUIRE_NATIVE", "") not in ("", "0")
        if version != "editable":
            self._tmp = tempfile.mkdtemp(prefix="pinhop-native-")
        built_any = False
        for library in builder.LIBRARIES:
            if version == "editable":
                target = library.path
            else:
                target = Path(self._tmp) / library.package / library.file_name
            print(f"pinhop: compiling the native library {library.name} (up to a minute)...",
                  file=sys.stderr)
            try:
                builder.build(target, library=library)
            except builder.NativeBuildError as exc:
                if required:
                    raise
                print(
                    f"pinhop: WARNING: the native library {library.name} was not built "
                    f"({exc}); without it pinhop cannot simulate (the physics step) or plans "
                    "in Python (the kernels) until it is (python -m pinhop.native.build)",
                    file=sys.stderr,
                )
                continue
            built_any = True
            if version != "editable":
                build_data["force_include"][str(target)] = (
                    f"pinhop/{library.package}/{library.file_name}"
                )
        if built_any:
            build_data["pure_python"] = False
            build_data["infer_tag"] = True

    def finalize(self, version: str, build_data: dict, artifact_path: str) -> None:
        """Remove the temporary build directory once the wheel holds the libraries."""
        tmp = getattr(self, "_tmp", None)
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
