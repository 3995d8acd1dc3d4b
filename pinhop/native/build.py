"""Compile pinhop's native libraries: the physics step and the planning kernels.

Two shared libraries, each compiled from the sorted ``*.cpp`` files of its own ``src/``
folder (``*.h`` files there are included by them) and stamped with a hash of all of those
files, its generated header's source and the compiler flags:

* :data:`FASTLOOP` (``pinhop/sim/native/_fastloop``): the simulator's continuous dynamics
  (:mod:`pinhop.sim.native`). Header-only Pinocchio (no link against ``libpinocchio``): it
  needs the headers of Pinocchio and Boost (the ``pin`` wheel's ``cmeel.prefix``) and of
  Eigen (the ``cmeel-eigen`` wheel). Its C++ header ``ph_layout.h`` is generated from
  ``pinhop/sim/native/layout.py`` into the build directory (never into the checkout).
* :data:`KERNELS` (``pinhop/native/_kernels``): pure C functions over doubles for the
  planners and the controller's tables (:mod:`pinhop.native`); no third-party headers.
  pinhop works without it (its Python code is the reference and the fallback), slower.

Used by the wheel's build hook (``hatch_build.py`` at the repository root, run by ``pip
install``) and by ``python -m pinhop.native.build`` (or the older
``python -m pinhop.sim.native.build``), which rebuilds both in place. A missing compiler or
header fails with a message naming it. This module must stay importable on its own (the
build hook loads it by path, before pinhop is installed): standard library only.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

#: The package root (``pinhop/``).
PACKAGE = Path(__file__).resolve().parent.parent
_SUFFIX = sysconfig.get_config_var("SHLIB_SUFFIX") or ".so"


class NativeBuildError(RuntimeError):
    """A native library could not be built (the message says why)."""


#: Compiler flags of every library (besides includes and defines). No floating-point
#: contraction: the libraries must do their Python references' arithmetic operation for
#: operation (FMA would round differently); no -ffast-math and no -march (the wheel runs on
#: any x86-64). -O3 and no errno from the math functions change no result (IEEE arithmetic
#: either way) and take 15 % off a step.
FLAGS = ("-O3", "-std=c++17", "-fPIC", "-shared", "-fvisibility=hidden", "-ffp-contract=off",
         "-fno-math-errno", "-fno-semantic-interposition", "-fno-plt")
#: GCC's inliner allowed further into Pinocchio's small spatial-algebra functions (6 % fewer
#: instructions per step, counted with callgrind); not given to other compilers.
GCC_FLAGS = ("--param=max-inline-insns-single=2000", "--param=max-inline-insns-auto=200",
             "--param=inline-unit-growth=400", "--param=large-function-growth=1000")
#: Definitions Pinocchio's CMake config adds for its Boost.Variant joint collection.
PINOCCHIO_DEFINES = (
    "BOOST_MPL_LIMIT_LIST_SIZE=30",
    "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "NDEBUG",
)
#: Name of the header generated from a library's layout (in the build directory).
HEADER_NAME = "ph_layout.h"


@dataclass(frozen=True)
class Library:
    """One shared library: where its sources are and how it is compiled.

    Attributes:
        name: File stem of the library (``_fastloop``), written next to ``package``.
        package: Folder of the Python package that loads it, relative to :data:`PACKAGE`.
        layout: The Python module its C++ header is generated from (None: no header).
        pinocchio: Compiled against Pinocchio's and Eigen's headers.
        hash_symbol: The C function returning the source hash the library was built from.
    """

    name: str
    package: str
    layout: str | None
    pinocchio: bool
    hash_symbol: str

    @property
    def directory(self) -> Path:
        """Folder of the loading package (the library is written here in a checkout)."""
        return PACKAGE / self.package

    @property
    def file_name(self) -> str:
        """File name of the compiled library (``_fastloop.so``)."""
        return self.name + _SUFFIX

    @property
    def path(self) -> Path:
        """The library's place in the checkout or installed package."""
        return self.directory / self.file_name

    @property
    def layout_path(self) -> Path | None:
        """The layout module's file, if the library has one."""
        return None if self.layout is None else self.directory / self.layout

    def sources(self) -> list[Path]:
        """Every source of the library: ``src/*.cpp`` and ``src/*.h``, sorted by name."""
        folder = self.directory / "src"
        return sorted([*folder.glob("*.cpp"), *folder.glob("*.h")], key=lambda p: p.name)

    def translation_units(self) -> list[Path]:
        """The ``src/*.cpp`` files the compiler is given, sorted by name."""
        return [path for path in self.sources() if path.suffix == ".cpp"]

    def has_sources(self) -> bool:
        """True in a source checkout (an installed wheel carries no sources)."""
        return bool(self.translation_units())

    def source_hash(self, layout: Path | None = None) -> str:
        """16 hex digits of the SHA-256 of the sources, the layout and the flags.

        Args:
            layout: Hash this file as the layout instead of the library's own (tests).
        """
        digest = hashlib.sha256()
        for path in self.sources():
            digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
        layout = layout if layout is not None else self.layout_path
        if layout is not None:
            digest.update(layout.read_bytes())
        digest.update(repr((FLAGS, GCC_FLAGS, self.defines())).encode())
        return digest.hexdigest()[:16]

    def defines(self) -> tuple[str, ...]:
        """Preprocessor definitions of the library's compile."""
        return PINOCCHIO_DEFINES if self.pinocchio else ("NDEBUG",)


#: The simulator's physics step (pinhop.sim.native).
FASTLOOP = Library("_fastloop", "sim/native", "layout.py", pinocchio=True,
                   hash_symbol="ph_source_hash")
#: The planners' and the controller's kernels (pinhop.native).
KERNELS = Library("_kernels", "native", None, pinocchio=False, hash_symbol="pk_source_hash")
#: Every library, in build order.
LIBRARIES = (FASTLOOP, KERNELS)


def _layout_module(library: Library):  # noqa: ANN202 - a module object
    """The library's layout module, loaded by path (this module must not import pinhop)."""
    import importlib.util

    assert library.layout_path is not None
    spec = importlib.util.spec_from_file_location(
        "_pinhop_native_layout_" + library.name, library.layout_path
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def generate_header(directory: Path, library: Library = FASTLOOP) -> Path:
    """Write the C++ header generated from the library's layout into ``directory``."""
    path = Path(directory) / HEADER_NAME
    path.write_text(_layout_module(library).header())
    return path


def _prefixes(search: list[str]) -> list[Path]:
    found = []
    for entry in search:
        prefix = Path(entry) / "cmeel.prefix"
        if prefix.is_dir() and prefix not in found:
            found.append(prefix)
    return found


def include_dirs(search: list[str] | None = None) -> list[Path]:
    """Include directories of Pinocchio (with Boost) and Eigen on ``search`` (sys.path).

    Raises:
        NativeBuildError: A header tree is missing.
    """
    prefixes = _prefixes(search if search is not None else list(sys.path))
    pinocchio = [
        p / "include" for p in prefixes if (p / "include/pinocchio/multibody.hpp").is_file()
    ]
    eigen = [
        p / "include/eigen3" for p in prefixes if (p / "include/eigen3/Eigen/Core").is_file()
    ]
    if not pinocchio:
        raise NativeBuildError(
            "Pinocchio's C++ headers were not found (the `pin` wheel's cmeel.prefix/include)"
        )
    if not eigen:
        raise NativeBuildError(
            "Eigen's headers were not found (install the `cmeel-eigen` wheel)"
        )
    return [pinocchio[0], eigen[0]]


def compiler() -> str:
    """The C++ compiler: ``$CXX``, else ``c++`` or ``g++`` on PATH."""
    for candidate in (os.environ.get("CXX"), "c++", "g++", "clang++"):
        # CXX may carry a launcher or flags ("ccache g++"): its first word must exist
        if candidate and candidate.split() and shutil.which(candidate.split()[0]):
            return candidate
    raise NativeBuildError("no C++ compiler found (set CXX, or install g++)")


def is_gcc(cxx: str) -> bool:
    """True when the compiler command ``cxx`` runs GCC (its ``--version`` says so)."""
    try:
        done = subprocess.run([*cxx.split(), "--version"], capture_output=True, text=True,
                              check=False, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return "Free Software Foundation" in done.stdout and "clang" not in done.stdout.lower()


def build(output: Path, search: list[str] | None = None, verbose: bool = False,
          library: Library = FASTLOOP) -> Path:
    """Compile ``library`` to ``output`` (atomically: a failed build leaves no file).

    Args:
        output: Path of the shared library to write.
        search: Directories to look for Pinocchio's headers in (default ``sys.path``).
        verbose: Print the compiler command.
        library: Which library.

    Returns:
        ``output``.

    Raises:
        NativeBuildError: No compiler, missing headers or sources, or a compiler error (its
            output is in the message).
    """
    prebuilt = os.environ.get("PINHOP_NATIVE_PREBUILT")
    if prebuilt:
        return _copy_prebuilt(library, Path(prebuilt), Path(output))
    units = library.translation_units()
    if not units:
        raise NativeBuildError(f"no sources in {library.directory / 'src'}")
    cxx = compiler()
    includes = include_dirs(search) if library.pinocchio else []
    with _atomic_output(Path(output)) as tmp_name, tempfile.TemporaryDirectory(
        prefix="pinhop-layout-"
    ) as generated:
        if library.layout is not None:
            generate_header(Path(generated), library)
        command = [
            *cxx.split(), *FLAGS, *(GCC_FLAGS if library.pinocchio and is_gcc(cxx) else ()),
            *(f"-D{d}" for d in library.defines()),
            f'-DPINHOP_SOURCE_HASH="{library.source_hash()}"',
            f"-I{generated}", f"-I{library.directory / 'src'}",
            *(f"-I{p}" for p in includes),
            *(str(unit) for unit in units), "-o", tmp_name,
        ]
        if verbose:
            print(" ".join(command), file=sys.stderr)
        try:
            done = subprocess.run(command, capture_output=True, text=True, check=False)
        except OSError as exc:
            raise NativeBuildError(f"could not run the compiler {cxx!r}: {exc}") from exc
        if done.returncode != 0:
            tail = "\n".join((done.stderr or done.stdout).splitlines()[-30:])
            raise NativeBuildError(f"{cxx} failed (exit {done.returncode}):\n{tail}")
    return Path(output)


@contextlib.contextmanager
def _atomic_output(output: Path) -> Iterator[str]:
    """A temporary path next to ``output``, renamed onto it when the block succeeds.

    (pinhop.atomic does the same for the package's outputs; this module must not import
    pinhop, see the module doc.)
    """
    output.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=output.name + ".", suffix=".tmp", dir=output.parent)
    os.close(fd)
    try:
        yield tmp_name
        os.replace(tmp_name, output)
    finally:
        if os.path.exists(tmp_name):
            os.unlink(tmp_name)


def built_hash(path: Path, library: Library) -> str:
    """The source hash a compiled library carries.

    Raises:
        OSError, AttributeError: It does not load or lacks the hash function.
    """
    import ctypes

    lib = ctypes.CDLL(str(path))
    function = getattr(lib, library.hash_symbol)
    function.restype = ctypes.c_char_p
    return function().decode()


def _copy_prebuilt(library: Library, root: Path, output: Path) -> Path:
    """Copy an already built library of this very source (``PINHOP_NATIVE_PREBUILT``).

    ``root`` is a checkout whose libraries are built (its ``pinhop/`` holds them), for
    builds that would otherwise compile the same sources again (the packaging test builds
    a wheel from the checkout): each library must load and carry its sources' hash.
    """
    built = root / "pinhop" / library.package / library.file_name
    if not built.is_file():
        raise NativeBuildError(f"PINHOP_NATIVE_PREBUILT={root}: no {built}")
    try:
        stamp = built_hash(built, library)
    except (OSError, AttributeError) as exc:
        raise NativeBuildError(f"PINHOP_NATIVE_PREBUILT: {built} does not load: {exc}") from exc
    if stamp != library.source_hash():
        raise NativeBuildError(
            f"PINHOP_NATIVE_PREBUILT: {built} was built from source {stamp}, not "
            f"{library.source_hash()}"
        )
    with _atomic_output(output) as tmp_name:
        shutil.copyfile(built, tmp_name)
    return output


def main() -> int:
    """Rebuild every library next to its package (for a source checkout)."""
    status = 0
    for library in LIBRARIES:
        try:
            build(library.path, verbose=True, library=library)
        except NativeBuildError as exc:
            print(f"pinhop native build of {library.name} failed: {exc}", file=sys.stderr)
            status = 1
        else:
            print(f"built {library.path}")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
