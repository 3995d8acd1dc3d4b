"""ctypes wrapper of the compiled reference-table kernels (``src/tables.cpp``).

Plain float vectors in, numpy arrays out: the packing of robots and plans into the vectors
lives with the callers (:mod:`pinhop.control.tables`), which keep the Python implementation
as the reference and as the fallback when the library is not built (every function here then
returns None).
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Sequence

import numpy as np

from pinhop.native import kernels

#: Doubles per robot vector and per flight vector (the kernels' layouts, checked at load).
ROBOT_SIZE = 22
FLIGHT_SIZE = 29
#: Doubles per stance vector: the quintics' duration, then 6 coefficients each of theta12,
#: theta23 and theta1.
STANCE_SIZE = 19
#: Doubles per table row: q_ref, step * v_ref, v_ref, tau_ff (ReferenceTable's layout).
ROW = 12

_P = ctypes.c_void_p
_I = ctypes.c_int64
_D = ctypes.c_double


def _library() -> ctypes.CDLL | None:
    """The kernels with the table functions declared, or None.

    Asked at each call, so that ``PINHOP_KERNELS=0`` switches to the Python tables at once.
    """
    lib = kernels()
    return None if lib is None else _declared(lib)


@functools.cache
def _declared(lib: ctypes.CDLL) -> ctypes.CDLL:
    for name in ("pk_tables_robot_size", "pk_tables_flight_size"):
        getattr(lib, name).restype = _I
        getattr(lib, name).argtypes = []
    if (lib.pk_tables_robot_size(), lib.pk_tables_flight_size()) != (ROBOT_SIZE, FLIGHT_SIZE):
        raise RuntimeError("pinhop's compiled table kernels do not match their wrapper: rebuild")
    lib.pk_flight_table.restype = _I
    lib.pk_flight_table.argtypes = [_P, _P, _P, _I, _I, _D, _P, _P]
    lib.pk_stance_table.restype = _I
    lib.pk_stance_table.argtypes = [_P, _P, _D, _I, _I, _P]
    lib.pk_flight_takeoff.restype = _I
    lib.pk_flight_takeoff.argtypes = [_P, _P, _P]
    lib.pk_flight_heights.restype = _I
    lib.pk_flight_heights.argtypes = [_P, _P, _P, _I, _D, _D, _I, _P]
    return lib


def available() -> bool:
    """True when the compiled table kernels are built, loaded and not switched off."""
    return _library() is not None


def _address(array: np.ndarray) -> int:
    return array.__array_interface__["data"][0]


def flight_rows(
    robots: np.ndarray,
    plan: Sequence[float],
    n: int,
    feedforward: bool,
    dip_from: float,
) -> tuple[np.ndarray, float] | None:
    """The flight table's rows (n, 12) and its lowest foot height from ``dip_from`` on.

    Args:
        robots: Two robot vectors, contiguous float64: the parameters the plan was made with
            (eq. 16, the COG), then those of the inverse dynamics.
        plan: The flight vector (:data:`FLIGHT_SIZE` floats).
        n: Grid points (>= 2) from 0 to T_fl.
        feedforward: Compute the knee and hip torques (else zero).
        dip_from: Time from which the foot's lowest point is sought [s].

    Returns:
        None when the library is not built; the minimum is NaN when no grid time reaches
        ``dip_from``.
    """
    lib = _library()
    if lib is None:
        return None
    if robots.shape != (2 * ROBOT_SIZE,) or len(plan) != FLIGHT_SIZE:
        raise ValueError("pk_flight_table: wrong robot or flight vector size")
    # one buffer: the plan, the rows, then the heights and the minimum
    buffer = np.empty(FLIGHT_SIZE + n * (ROW + 1) + 1)
    buffer[:FLIGHT_SIZE] = plan
    address = _address(buffer)
    robot = _address(robots)
    rows = address + 8 * FLIGHT_SIZE
    status = lib.pk_flight_table(
        robot, robot + 8 * ROBOT_SIZE, address, n, int(feedforward), dip_from,
        rows, rows + 8 * ROW * n,
    )
    if status != 0:
        raise ValueError(f"pk_flight_table needs n >= 2 grid points, got {n}")
    return buffer[FLIGHT_SIZE : FLIGHT_SIZE + ROW * n].reshape(n, ROW), float(buffer[-1])


def stance_rows(
    robot: np.ndarray, polynomials: Sequence[float], duration: float, n: int, feedforward: bool
) -> np.ndarray | None:
    """The stance table's rows (n, 12), or None when the library is not built.

    Args:
        robot: A robot vector (contiguous float64; only its first :data:`ROBOT_SIZE` are read).
        polynomials: The stance vector (:data:`STANCE_SIZE` floats).
        duration: The stance's duration [s].
        n: Grid points (>= 2) from 0 to ``duration``.
        feedforward: Compute the ankle, knee and hip torques (else zero).
    """
    lib = _library()
    if lib is None:
        return None
    if robot.size < ROBOT_SIZE or len(polynomials) != STANCE_SIZE:
        raise ValueError("pk_stance_table: wrong robot or stance vector size")
    buffer = np.empty(STANCE_SIZE + ROW * n)
    buffer[:STANCE_SIZE] = polynomials
    address = _address(buffer)
    status = lib.pk_stance_table(
        _address(robot), address, duration, n, int(feedforward), address + 8 * STANCE_SIZE
    )
    if status != 0:
        raise ValueError(f"pk_stance_table needs n >= 2 grid points, got {n}")
    return buffer[STANCE_SIZE:].reshape(n, ROW)


def takeoff_angles(robots: np.ndarray, plan: Sequence[float]) -> tuple[float, ...] | None:
    """A flight's take-off angles and their two derivatives (9 floats), or None if not built.

    Args:
        robots: Robot vector(s), contiguous float64 (the first :data:`ROBOT_SIZE` are read:
            the parameters the plan was made with).
        plan: The flight vector (:data:`FLIGHT_SIZE` floats).

    Returns:
        (z12, z12dot, z12ddot, z23, z23dot, z23ddot, theta3, theta3dot, theta3ddot).
    """
    lib = _library()
    if lib is None:
        return None
    if robots.size < ROBOT_SIZE or len(plan) != FLIGHT_SIZE:
        raise ValueError("pk_flight_takeoff: wrong robot or flight vector size")
    buffer = np.empty(FLIGHT_SIZE + 9)
    buffer[:FLIGHT_SIZE] = plan
    address = _address(buffer)
    lib.pk_flight_takeoff(_address(robots), address, address + 8 * FLIGHT_SIZE)
    return tuple(buffer[FLIGHT_SIZE:].tolist())


def foot_heights(
    robots: np.ndarray, plan: Sequence[float], rule: np.ndarray, start: float, stop: float,
    n: int,
) -> np.ndarray | None:
    """A flight's foot heights on ``numpy.linspace(start, stop, n)``, or None if not built.

    Args:
        robots: Robot vector(s), contiguous float64 (the first :data:`ROBOT_SIZE` are read:
            the parameters the plan was made with).
        plan: The flight vector (:data:`FLIGHT_SIZE` floats).
        rule: The quadrature of theta3 at ``start``: its nodes on [0, 1], then its weights
            (contiguous float64, even size).
        start: First time [s], in [0, stop).
        stop: Last time [s].
        n: Points (>= 2).
    """
    lib = _library()
    if lib is None:
        return None
    if robots.size < ROBOT_SIZE or len(plan) != FLIGHT_SIZE or rule.size % 2:
        raise ValueError("pk_flight_heights: wrong robot, flight or rule vector size")
    buffer = np.empty(FLIGHT_SIZE + n)
    buffer[:FLIGHT_SIZE] = plan
    address = _address(buffer)
    status = lib.pk_flight_heights(_address(robots), address, _address(rule), rule.size // 2,
                                   start, stop, n, address + 8 * FLIGHT_SIZE)
    if status != 0:
        raise ValueError(f"pk_flight_heights needs n >= 2 points, got {n}")
    return buffer[FLIGHT_SIZE:]
