"""Shared by the tests that run the compiled backend."""

from __future__ import annotations

import pytest


def require_native() -> None:
    """Skip when the native backend is not built; in CI (``CI`` set) fail instead.

    ``.ci/run`` builds it with ``PINHOP_REQUIRE_NATIVE=1``, so a missing library there is an
    install error that must not hide behind a skip.
    """
    import os

    from pinhop.sim import native

    reason = native.unavailable_reason()
    if reason is None:
        return
    if os.environ.get("CI") or os.environ.get("PINHOP_REQUIRE_NATIVE", "") not in ("", "0"):
        pytest.fail(f"the native backend is required in CI: {reason}")
    pytest.skip(reason)


def require_kernels() -> None:
    """Skip when the compiled kernels (pinhop.native) are not built; in CI fail instead."""
    import os

    import pinhop.native

    reason = pinhop.native.unavailable_reason()
    if reason is None:
        return
    if os.environ.get("CI") or os.environ.get("PINHOP_REQUIRE_NATIVE", "") not in ("", "0"):
        pytest.fail(f"the compiled kernels are required in CI: {reason}")
    pytest.skip(reason)
