"""Helpers shared by the model-layer tests."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def assert_batch_close(
    actual: npt.ArrayLike, expected: npt.ArrayLike, rtol: float, what: str
) -> None:
    """Compare batches (first axis = state index), relative to the batch's largest magnitude.

    Single components pass through zero on some state (a point on a joint axis does not
    move), so a per-element rtol would demand exact zeros; the absolute tolerance is
    ``rtol`` times the largest magnitude of ``expected`` over the batch.
    """
    actual_arr = np.asarray(actual, dtype=float)
    expected_arr = np.asarray(expected, dtype=float)
    scale = float(np.abs(expected_arr).max())
    np.testing.assert_allclose(
        actual_arr,
        expected_arr,
        rtol=rtol,
        atol=rtol * scale,
        err_msg=f"{what} (batch scale {scale:.3g}, first axis = state index)",
    )
