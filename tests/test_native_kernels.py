"""The kernels library (pinhop.native): built from its sources, current, and switchable off.

Each kernel's agreement with its Python reference is tested beside the Python function; this
file checks the library itself: it carries the hash of the checkout's sources and the ABI
the loader speaks, ``PINHOP_KERNELS=0`` makes callers fall back, and a stale or missing
build is reported (not used).
"""

from __future__ import annotations

import pinhop.native
from pinhop.native import build
from tests.native_support import require_kernels


def test_the_kernels_library_is_built_from_these_sources():
    require_kernels()
    lib = pinhop.native.kernels()
    assert lib is not None
    assert lib.pk_abi_version() == pinhop.native.ABI_VERSION
    assert lib.pk_source_hash().decode() == build.KERNELS.source_hash()


def test_the_environment_switch_turns_the_kernels_off(monkeypatch):
    require_kernels()
    monkeypatch.setenv("PINHOP_KERNELS", "0")
    assert pinhop.native.kernels() is None
    assert "PINHOP_KERNELS=0" in (pinhop.native.unavailable_reason() or "")
    monkeypatch.delenv("PINHOP_KERNELS")
    assert pinhop.native.kernels() is not None


def test_a_stale_or_missing_build_is_not_used(monkeypatch, tmp_path):
    require_kernels()
    monkeypatch.setattr(build.Library, "source_hash", lambda self, layout=None: "0" * 16)
    pinhop.native._load.cache_clear()
    try:
        assert pinhop.native.kernels() is None
        assert "stale" in pinhop.native.unavailable_reason()
    finally:
        monkeypatch.undo()
        pinhop.native._load.cache_clear()
    assert pinhop.native.kernels() is not None


def test_every_source_file_counts_in_the_hash(monkeypatch, tmp_path):
    import shutil

    for library in build.LIBRARIES:
        assert library.translation_units(), f"{library.name} has no sources"
        copy = tmp_path / library.package
        shutil.copytree(library.directory / "src", copy / "src")
        if library.layout_path is not None:
            shutil.copy(library.layout_path, copy / library.layout)
    monkeypatch.setattr(build, "PACKAGE", tmp_path)
    for library in build.LIBRARIES:
        before = library.source_hash()
        header = library.directory / "src" / "zz_extra.h"
        header.write_text("// a new header\n")  # a header no .cpp includes yet still counts
        added = library.source_hash()
        header.write_text("// another text\n")
        assert len({before, added, library.source_hash()}) == 3, library.name
        header.unlink()
        assert library.source_hash() == before
