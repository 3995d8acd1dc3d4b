"""Compile pinhop's native inner loop (``src/``) against Pinocchio's C++ headers.

Used by the wheel's build hook (``hatch_build.py`` at the repository root, run by
``pip install``) and by ``python -m pinhop.sim.native.build`` to rebuild in place. The
library is header-only Pinocchio (no link against ``libpinocchio``): it needs a C++17
compiler, the headers of Pinocchio and Boost (shipped in the ``pin`` wheel's
``cmeel.prefix``) and of Eigen (the ``cmeel-eigen`` wheel). Without them the build fails
with a message naming what is missing, and pinhop cannot simulate until it is built.

This module must stay importable on its own (the build hook loads it by path, before pinhop
is installed): standard library only.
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
from pathlib import Path

#: The sources: the one translation unit src/api.cpp and the parts it includes (src/*.h).
SOURCE_DIR = Path(__file__).with_name("src")
SOURCE = SOURCE_DIR / "api.cpp"
#: The boundary's one definition, from which the build generates the C++ header.
LAYOUT = Path(__file__).with_name("layout.py")
#: Name of the generated header (written to the build directory, never to the checkout).
HEADER_NAME = "ph_layout.h"
#: File name of the compiled library, next to the source.
LIBRARY_NAME = "_fastloop" + (sysconfig.get_config_var("SHLIB_SUFFIX") or ".so")
#: Definitions Pinocchio's CMake config adds for its Boost.Variant joint collection.
DEFINES = (
    "BOOST_MPL_LIMIT_LIST_SIZE=30",
    "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "NDEBUG",
)


class NativeBuildError(RuntimeError):
    """The native library could not be built (the message says why)."""


#: Compiler flags (besides the includes). No floating-point contraction: the library must
#: do the Python oracle's arithmetic operation for operation (FMA would round differently);
#: no -ffast-math and no -march (the wheel runs on any x86-64). -O3 and no errno from the math
#: functions change no result (IEEE arithmetic either way) and take 15 % off a step.
FLAGS = ("-O3", "-std=c++17", "-fPIC", "-shared", "-fvisibility=hidden", "-ffp-contract=off",
         "-fno-math-errno", "-fno-semantic-interposition", "-fno-plt")
#: GCC's inliner allowed further into Pinocchio's small spatial-algebra functions (6 % fewer
#: instructions per step, counted with callgrind); not given to other compilers.
GCC_FLAGS = ("--param=max-inline-insns-single=2000", "--param=max-inline-insns-auto=200",
             "--param=inline-unit-growth=400", "--param=large-function-growth=1000")


def sources(directory: Path = SOURCE_DIR) -> list[Path]:
    """The library's source files: ``src/*.cpp`` and ``src/*.h``, sorted."""
    return sorted([*directory.glob("*.cpp"), *directory.glob("*.h")])


def source_hash(directory: Path = SOURCE_DIR, layout: Path = LAYOUT) -> str:
    """16 hex digits of the SHA-256 of the sources, the layout and the flags: stamps a build."""
    digest = hashlib.sha256()
    for path in sources(directory):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    digest.update(layout.read_bytes())
    digest.update(repr((FLAGS, GCC_FLAGS, DEFINES)).encode())
    return digest.hexdigest()[:16]


def _layout_module():  # noqa: ANN202 - a module object
    """pinhop/sim/native/layout.py, loaded by path (this module must not import pinhop)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("_pinhop_native_layout", LAYOUT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def generate_header(directory: Path) -> Path:
    """Write the C++ header generated from :mod:`pinhop.sim.native.layout` into ``directory``."""
    path = Path(directory) / HEADER_NAME
    path.write_text(_layout_module().header())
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


def build(output: Path, search: list[str] | None = None, verbose: bool = False) -> Path:
    """Compile the library to ``output`` (atomically: a failed build leaves no file).

    Args:
        output: Path of the shared library to write.
        search: Directories to look for the headers in (default ``sys.path``).
        verbose: Print the compiler command.

    Returns:
        ``output``.

    Raises:
        NativeBuildError: No compiler, missing headers, or a compiler error (its output is
            in the message).
    """
    prebuilt = os.environ.get("PINHOP_NATIVE_PREBUILT")
    if prebuilt:
        return _copy_prebuilt(Path(prebuilt), Path(output))
    cxx = compiler()
    includes = include_dirs(search)
    with _atomic_output(Path(output)) as tmp_name, tempfile.TemporaryDirectory(
        prefix="pinhop-layout-"
    ) as generated:
        generate_header(Path(generated))
        command = [
            *cxx.split(), *FLAGS, *(GCC_FLAGS if is_gcc(cxx) else ()),
            *(f"-D{d}" for d in DEFINES),
            f'-DPINHOP_SOURCE_HASH="{source_hash()}"',
            f"-I{generated}",
            *(f"-I{p}" for p in includes),
            str(SOURCE), "-o", tmp_name,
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


def _copy_prebuilt(library: Path, output: Path) -> Path:
    """Copy an already built library of this very source (``PINHOP_NATIVE_PREBUILT``).

    For builds that would otherwise compile the same source again (the packaging test
    builds a wheel from the checkout): the library must load and carry this source's hash.
    """
    import ctypes

    if not library.is_file():
        raise NativeBuildError(f"PINHOP_NATIVE_PREBUILT={library}: no such file")
    try:
        lib = ctypes.CDLL(str(library))
        lib.ph_source_hash.restype = ctypes.c_char_p
        built = lib.ph_source_hash().decode()
    except (OSError, AttributeError) as exc:
        raise NativeBuildError(f"PINHOP_NATIVE_PREBUILT={library} does not load: {exc}") from exc
    if built != source_hash():
        raise NativeBuildError(
            f"PINHOP_NATIVE_PREBUILT={library} was built from source {built}, not "
            f"{source_hash()}"
        )
    with _atomic_output(output) as tmp_name:
        shutil.copyfile(library, tmp_name)
    return output


def main() -> int:
    """Rebuild the library next to its source (for a source checkout)."""
    target = Path(__file__).with_name(LIBRARY_NAME)
    try:
        build(target, verbose=True)
    except NativeBuildError as exc:
        print(f"pinhop native build failed: {exc}", file=sys.stderr)
        return 1
    print(f"built {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
