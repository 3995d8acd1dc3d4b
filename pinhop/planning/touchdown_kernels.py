"""The touch-down pipeline's compiled kernels (``pinhop/native/src/touchdown.cpp``), via ctypes.

Three kernels, each the twin of a Python reference kept beside it as the fallback and as the
oracle the tests compare it with on random states:

* :func:`impact` -- the paper's Newton-Euler impact (``impact._newton_euler_system`` and its
  9 x 9 solve) and the kinetic energies before and after it (Pinocchio's
  ``computeKineticEnergy``);
* :func:`foot_fixed` -- the foot-fixed equations of motion (``stance.foot_fixed_dynamics``'s
  KKT solve on Pinocchio's ``crba`` / ``nonLinearEffects`` / ankle Jacobian) as what they
  are with the ankle at the planar root's origin: a fixed-base three-link chain;
* :func:`touchdown` -- the two above and eq. (28)'s COG abscissas in one call (the
  touch-down pipeline's numbers);
* :func:`stance_path_fault` -- the decision of ``stance._check_path`` (joint limits, knee and
  hip above the foothold at the check samples).

Each returns ``None`` when it cannot answer (no compiled library, kernels switched off by
:func:`enabled`, or a robot whose Pinocchio model is not the paper's chain, see
:func:`paper_chain`); the caller then runs its Python path. Results agree with the references
to round-off (a different summation order and elimination), not bit for bit.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import threading
from collections.abc import Iterator

import numpy as np

from pinhop.model.robot import Robot
from pinhop.native import kernels as native_kernels

#: Doubles per parameter array (the kernels' ``Param`` enum).
PARAM_COUNT = 16
_INPUT, _OUTPUT = 64, 32
#: Cached per-object entries kept before the caches are cleared (a body-mass estimate makes
#: a new robot per touch-down).
_CACHE_LIMIT = 64

_state = {"enabled": True}


class _Kernels:
    """The loaded library's functions with their ctypes signatures."""

    def __init__(self, lib: ctypes.CDLL) -> None:
        ptr, i64 = ctypes.c_void_p, ctypes.c_int64
        self.impact = lib.pk_impact_newton_euler
        self.impact.argtypes = [ptr, ptr, ptr, ptr]
        self.impact.restype = i64
        self.touchdown = lib.pk_touchdown
        self.touchdown.argtypes = [ptr, ptr, ptr, ptr, ptr, ptr]
        self.touchdown.restype = i64
        self.foot_fixed = lib.pk_foot_fixed_dynamics
        self.foot_fixed.argtypes = [ptr, ptr, ptr, ptr, ptr]
        self.foot_fixed.restype = i64
        self.path = lib.pk_stance_path
        self.path.argtypes = [ptr, ptr, ctypes.c_double, i64, ptr, ptr]
        self.path.restype = None
        count = lib.pk_touchdown_param_count
        count.restype = i64
        if count() != PARAM_COUNT:
            raise ImportError(f"touchdown kernels: {count()} parameters, expected {PARAM_COUNT}")


_wrapped: dict[int, _Kernels] = {}


def _kernels() -> _Kernels | None:
    """The library's touch-down functions, or ``None`` (see :func:`available`)."""
    if not _state["enabled"]:
        return None
    lib = native_kernels()  # None when not built, stale, or PINHOP_KERNELS=0
    if lib is None:
        return None
    wrapped = _wrapped.get(id(lib))
    if wrapped is None:
        wrapped = _wrapped[id(lib)] = _Kernels(lib)
    return wrapped


@contextlib.contextmanager
def enabled(on: bool) -> Iterator[None]:
    """Switch the kernels on or off within a ``with`` block (tests run both paths)."""
    before = _state["enabled"]
    _state["enabled"] = on
    try:
        yield
    finally:
        _state["enabled"] = before


def available() -> bool:
    """True when the compiled kernels are loaded and switched on."""
    return _kernels() is not None


class _Buffers(threading.local):
    """Per-thread input and output arrays and their addresses (no allocation per call)."""

    def __init__(self) -> None:
        self.inp = np.zeros(_INPUT)
        self.out = np.zeros(_OUTPUT)
        self.fault = np.zeros(2, dtype=np.int64)
        base = self.inp.ctypes.data
        step = self.inp.itemsize
        self.at = [base + step * k for k in range(_INPUT)]
        self.out_at = self.out.ctypes.data
        self.fault_at = self.fault.ctypes.data


_buffers = _Buffers()


class _RobotEntry:
    """What the kernels need of one robot at one gravity, read once.

    Its parameter array and its knee and hip limits (with their addresses), and whether it
    is the paper's chain (:func:`paper_chain`).
    """

    __slots__ = ("robot", "gravity", "arrays", "params_at", "limits_at", "chain")

    def __init__(self, robot: Robot, gravity: list[float], structural: bool) -> None:
        params = robot.params
        values = [link.length for link in params.links]
        values += [link.mass for link in params.links]
        values += [link.inertia for link in params.links]
        values += [params.alpha, params.beta, params.gamma, params.gravity]
        values += [params.cog_lever_a, params.cog_lever_b, params.cog_lever_c]
        model = robot.model
        (_, knee), (_, hip) = robot.limited_joints
        lower, upper = model.lowerPositionLimit, model.upperPositionLimit
        limits = [lower[knee], upper[knee], lower[hip], upper[hip]]
        self.robot = robot
        self.gravity = gravity
        self.arrays = (np.array(values, dtype=float), np.array(limits, dtype=float))
        for array in self.arrays:
            array.flags.writeable = False
        self.params_at = self.arrays[0].ctypes.data
        self.limits_at = self.arrays[1].ctypes.data
        gx, gy, gz = gravity
        self.chain = structural and gx == 0.0 and gz == 0.0 and gy < 0.0


_entries: dict[int, _RobotEntry] = {}


def _entry(robot: Robot) -> _RobotEntry:
    """The robot's entry: built at its first use, and again when its gravity changed."""
    gravity = robot.model.gravity.linear.tolist()
    entry = _entries.get(id(robot))
    if entry is None or entry.robot is not robot or entry.gravity != gravity:
        if len(_entries) >= _CACHE_LIMIT:
            _entries.clear()
        entry = _entries[id(robot)] = _RobotEntry(robot, gravity, _is_paper_chain(robot))
    return entry


def _is_paper_chain(robot: Robot) -> bool:
    model = robot.model
    params = robot.loaded_params
    if (model.njoints, model.nq, model.nv) != (4, 6, 5):
        return False
    kinds = [joint.shortname() for joint in model.joints][1:]
    if kinds != ["JointModelPlanar", "JointModelRZ", "JointModelRZ"]:
        return False
    if not model.jointPlacements[1].isIdentity():
        return False
    for joint_id, link in ((2, params.lower_leg), (3, params.upper_leg)):
        placement = model.jointPlacements[joint_id]
        if not np.array_equal(placement.rotation, np.eye(3)):
            return False
        if not np.array_equal(placement.translation, [link.length, 0.0, 0.0]):
            return False
    for joint_id, link in enumerate(params.links, start=1):
        inertia = model.inertias[joint_id]
        lever = np.asarray(inertia.lever)
        if float(inertia.mass) != link.mass or float(inertia.inertia[2, 2]) != link.inertia:
            return False
        if lever[1] != 0.0 or lever[2] != 0.0:
            return False
        if not math.isclose(lever[0], link.com_ratio * link.length, rel_tol=1e-15):
            return False
    frame = model.frames[robot.ankle_frame]
    return frame.parentJoint == 1 and not np.any(frame.placement.translation)


def paper_chain(robot: Robot) -> bool:
    """True when ``robot``'s Pinocchio model is exactly the chain the kernels compute.

    The planar root at the ankle F, revolute knee and hip about Z placed along each link's
    x axis at the links' lengths, each link's COM on its axis with the parameters' mass and
    inertia, and gravity along -Y. Checked once per robot and gravity.
    """
    return _entry(robot).chain


def _chain_kernels(robot: Robot) -> tuple[_Kernels, _RobotEntry] | None:
    """The kernels and the robot's entry when both are there and it is the paper's chain."""
    kernels = _kernels()
    if kernels is None:
        return None
    entry = _entry(robot)
    return (kernels, entry) if entry.chain else None


def impact(
    robot: Robot, q: np.ndarray, v: np.ndarray
) -> tuple[list[float], float | None, float | None] | None:
    """The Newton-Euler impact of a checked state, compiled; ``None``: use the Python path.

    Returns:
        ``(x, energy_before, energy_after)``: ``x`` the 9 unknowns of the Newton-Euler system
        (theta12dot+, theta23dot+, theta3dot+, P_F, P_K, P_H); the energies [J] are those of
        the paper's chain (``None`` each unless :func:`paper_chain`, then Pinocchio's).
    """
    kernels = _kernels()
    if kernels is None:
        return None
    entry = _entry(robot)
    buffers = _buffers
    buffers.inp[0:6] = q
    buffers.inp[6:11] = v
    if kernels.impact(entry.params_at, buffers.at[0], buffers.at[6], buffers.out_at) != 0:
        return None
    out = buffers.out[0:11].tolist()
    if not entry.chain:
        return out[0:9], None, None
    return out[0:9], out[9], out[10]


def foot_fixed(
    robot: Robot, q: np.ndarray, v: np.ndarray, tau: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """``foot_fixed_dynamics`` of checked inputs, compiled; ``None``: use the Python path."""
    chain = _chain_kernels(robot)
    if chain is None:
        return None
    kernels, entry = chain
    buffers = _buffers
    buffers.inp[0:6] = q
    buffers.inp[6:11] = v
    buffers.inp[11:16] = tau
    at = buffers.at
    if kernels.foot_fixed(entry.params_at, at[0], at[6], at[11], buffers.out_at) != 0:
        return None
    out = buffers.out
    return out[0:5].copy(), out[5:7].copy()


def stance_path_fault(
    robot: Robot,
    coefficients: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]],
    duration: float,
    samples: int,
) -> int | None:
    """The first fault ``stance._check_path`` would find; ``None``: use the Python path.

    ``coefficients``: the quintics of theta12, theta23, theta1 (c0..c5 in s = t / T each).
    The kernel computes the same samples and polynomial values as the Python check (same
    operations); its sines may differ from numpy's by an ulp, which can only matter for a
    sample exactly on a bound, so the caller runs the Python check when a fault is found
    (which raises with its message).

    Returns:
        0: none; 1, 2: the knee's, the hip's angle leaves its limits; 3, 4: the knee, the
        hip goes below the foothold.
    """
    kernels = _kernels()
    if kernels is None:
        return None
    entry = _entry(robot)
    buffers = _buffers
    buffers.inp[0:18] = coefficients[0] + coefficients[1] + coefficients[2]
    at = buffers.at
    kernels.path(entry.params_at, at[0], duration, samples, entry.limits_at, buffers.fault_at)
    return int(buffers.fault[0])


def touchdown(
    robot: Robot, q: np.ndarray, v: np.ndarray, tau: np.ndarray, q_takeoff: np.ndarray
) -> tuple[list[float], float, float, np.ndarray, float, float] | None:
    """The touch-down pipeline's numbers in one call; ``None``: use the Python path.

    Checked inputs: the state ``q, v`` before the impact, the held generalized forces
    ``tau``, the next take-off's configuration ``q_takeoff``. Only for the paper's chain.

    Returns:
        ``(x, energy_before, energy_after, a_plus, x_cog, x_cog_takeoff)``: :func:`impact`'s
        numbers, :func:`foot_fixed`'s acceleration after the impact with ``tau`` held, and
        X_G of ``q`` and of ``q_takeoff`` (``pinhop.planning.touchdown.cog_x``), each the
        same bits as the separate kernels give.
    """
    chain = _chain_kernels(robot)
    if chain is None:
        return None
    kernels, entry = chain
    buffers = _buffers
    inp = buffers.inp
    inp[0:6] = q
    inp[6:11] = v
    inp[11:16] = tau
    inp[16:22] = q_takeoff
    at = buffers.at
    if kernels.touchdown(entry.params_at, at[0], at[6], at[11], at[16], buffers.out_at) != 0:
        return None
    out = buffers.out[0:18].tolist()
    return out[0:9], out[9], out[10], np.array(out[11:16]), out[16], out[17]
