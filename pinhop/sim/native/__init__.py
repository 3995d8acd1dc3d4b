"""pinhop's compiled simulation backend: the inner loop of the simulator in C++.

The Python backend (:mod:`pinhop.sim.simulator`) spends about 35 us per integrator step in
Python around Pinocchio calls that cost under 5 us, plus the controller's call at every step.
This backend runs the very same step (``fastloop.cpp`` ports ``_Run``, the linearly implicit
integrator, the flight projection, the event location and the ground, operation for
operation, over Pinocchio's C++ API) and calls back into Python only where something
discrete happens: at each touch-down and take-off, when the controller's
:class:`~pinhop.control.interface.CommandSchedule` expires, on a failure and at the end.
The controller must therefore be a
:class:`~pinhop.control.interface.ScheduledController`; tests check that both backends
give the same run to round-off.

The library is built by ``pip install`` (the build hook compiles ``fastloop.cpp``; see
:mod:`pinhop.sim.native.build`). :func:`load` returns it, or raises
:class:`NativeUnavailable` saying why (no compiler at install time, a stale build).
"""

from __future__ import annotations

import ctypes
import functools
import math
import threading

import numpy as np
import pinocchio as pin

from pinhop.errors import ConfigurationError, PinhopError
from pinhop.sim.native.build import LIBRARY_NAME, SOURCE, source_hash

ABI_VERSION = 3

# Layouts, mirrored from fastloop.cpp (ph_layout checks the sizes).
S_T, S_Q, S_V, S_MODE, S_ANCHOR, S_SLIP, S_STEP_START_X = 0, 1, 7, 12, 13, 15, 16
S_LAST_ZMP, S_INV_T0, S_INV_COM0, S_INV_VCOM0, S_INV_MU, S_STEPS = 17, 18, 19, 21, 23, 24
S_EVENT_KIND, S_EVENT_T, S_EVENT_FOOT, S_RISER, S_RISER_X, S_RISER_DEPTH = 25, 26, 27, 29, 30, 31
S_LOG_SIZE, S_SIZE = 32, 33
(C_DT_FLIGHT, C_DT_STANCE, C_LIFT_OFF, C_EVENT_TOL, C_RISER_DEPTH, C_DIVERGED, C_MIN_COG,
 C_MAX_TILT, C_ZMP_TOL, C_MAX_SLIP, C_MAX_PEN, C_TOE, C_HEEL, C_K, C_C, C_MU, C_KT, C_CT,
 C_PROJECTION, C_FLOOR) = range(20)
C_MASS, C_GX, C_GY, C_SIZE = C_FLOOR + 5, C_FLOOR + 6, C_FLOOR + 7, C_FLOOR + 8
(SC_START, SC_STEP, SC_DURATION, SC_N, SC_KP) = range(5)
SC_KD = SC_KP + 3
(SC_HAS_WINDOW, SC_WLO, SC_WHI, SC_HAS_SINK, SC_FX, SC_FY, SC_LEVER_A, SC_LEVER_B,
 SC_VALID_UNTIL, SC_SIZE) = range(SC_KD + 3, SC_KD + 13)
R_END, R_EVENT, R_EXPIRED, R_FAILED, R_BUFFER, R_RECORDED, R_ERROR = 0, 1, 2, 3, 4, 5, -1
#: Failure codes of ph_run (the messages are built in Python from the state).
FAILURES = {1: "diverged", 2: "fell", 3: "fell", 4: "penetration", 5: "tipped", 6: "slipped",
            7: "riser"}


class NativeUnavailable(PinhopError):
    """The compiled backend cannot be used here (the message says why)."""


_double_p = ctypes.POINTER(ctypes.c_double)


def _declare(lib: ctypes.CDLL) -> None:
    p, i, d, vp = _double_p, ctypes.c_int, ctypes.c_double, ctypes.c_void_p
    lib.ph_abi_version.restype = i
    lib.ph_source_hash.restype = ctypes.c_char_p
    lib.ph_layout.argtypes = [i]
    lib.ph_layout.restype = i
    lib.ph_new.argtypes = [ctypes.POINTER(i), p, p, p, p, i, p]
    lib.ph_new.restype = vp
    lib.ph_free.argtypes = [vp]
    lib.ph_free.restype = None
    lib.ph_set_config.argtypes = [vp, p]
    lib.ph_set_config.restype = None
    lib.ph_aba.argtypes = [vp, p, p, p, p, p]
    lib.ph_aba.restype = None
    lib.ph_error.argtypes = [vp]
    lib.ph_error.restype = ctypes.c_char_p
    lib.ph_run.argtypes = [
        vp, p, p, p, d, i, vp, vp, vp, vp, vp, vp, vp, vp, vp, ctypes.c_long,
        ctypes.POINTER(i),
    ]
    lib.ph_run.restype = i


@functools.cache
def _load() -> ctypes.CDLL | str:
    path = SOURCE.with_name(LIBRARY_NAME)
    if not path.is_file():
        return (
            f"the native library {path.name} was not built (pip install needs a C++17 "
            "compiler; `python -m pinhop.sim.native.build` builds it in a source checkout)"
        )
    try:
        lib = ctypes.CDLL(str(path))
        _declare(lib)
    except (OSError, AttributeError) as exc:
        return f"the native library {path} does not load: {exc}"
    if lib.ph_abi_version() != ABI_VERSION:
        return f"the native library {path} has ABI {lib.ph_abi_version()}, expected {ABI_VERSION}"
    sizes = (lib.ph_layout(0), lib.ph_layout(1), lib.ph_layout(2))
    if sizes != (S_SIZE, C_SIZE, SC_SIZE):
        return f"the native library's layouts {sizes} differ from {(S_SIZE, C_SIZE, SC_SIZE)}"
    built = lib.ph_source_hash().decode()
    if SOURCE.is_file() and built != source_hash():
        return (
            f"the native library {path.name} is stale (built from source {built}, the source "
            f"is now {source_hash()}): reinstall (`make install`) or run "
            "`python -m pinhop.sim.native.build`"
        )
    return lib


def load() -> ctypes.CDLL:
    """The compiled library.

    Raises:
        NativeUnavailable: It was not built, does not load, or is stale.
    """
    lib = _load()
    if isinstance(lib, str):
        raise NativeUnavailable(lib)
    return lib


def available() -> bool:
    """True when :func:`load` succeeds."""
    return not isinstance(_load(), str)


def unavailable_reason() -> str | None:
    """Why the backend is unavailable, None when it is available."""
    lib = _load()
    return lib if isinstance(lib, str) else None


_LOG_DTYPES = {"phase": np.int8, "zmp_valid": np.bool_}


def _ptr(array: np.ndarray, dtype: type = np.float64) -> ctypes.c_void_p:
    """A pointer to ``array``'s data, which must be C-contiguous of ``dtype``."""
    if array.dtype != dtype or not array.flags.c_contiguous:
        raise TypeError(f"native: expected a C-contiguous {np.dtype(dtype)} array, got "
                        f"{array.dtype} (contiguous: {array.flags.c_contiguous})")
    return ctypes.c_void_p(array.ctypes.data)


def _dptr(array: np.ndarray) -> ctypes._Pointer:  # type: ignore[type-arg]
    """A ``double*`` to ``array``'s data (C-contiguous float64, checked)."""
    return ctypes.cast(_ptr(array), _double_p)


def log_pointers(buffers: dict[str, np.ndarray]) -> list[ctypes.c_void_p]:
    """Pointers to a LogRecorder's buffers in ph_run's order (dtypes checked)."""
    names = ("t", "q", "v", "tau", "phase", "foot", "grf", "zmp", "zmp_valid")
    return [_ptr(buffers[name], _LOG_DTYPES.get(name, np.float64)) for name in names]


def model_key(model: pin.Model, edges: np.ndarray, heights: np.ndarray) -> tuple:
    """What a :class:`NativeModel` is built from: rebuild when it changes."""
    parts = [np.asarray(model.gravity.linear, dtype=float), edges, heights]
    for j in range(1, model.njoints):
        parts.append(model.jointPlacements[j].homogeneous.reshape(-1))
        inertia = model.inertias[j]
        parts.append(np.concatenate([[inertia.mass], inertia.lever, inertia.inertia.reshape(-1)]))
    return tuple(np.concatenate([np.ravel(p) for p in parts]).tolist())


def terrain_profile(terrain: object) -> tuple[np.ndarray, np.ndarray] | None:
    """``(edges, heights)`` of a piecewise-flat terrain, None for another kind."""
    from pinhop.sim.terrain import FlatTerrain, StepTerrain

    if type(terrain) is FlatTerrain:
        return np.zeros(0), np.array([terrain.level], dtype=float)
    if type(terrain) is StepTerrain:
        return np.array(terrain.edges, dtype=float), np.array(terrain.heights, dtype=float)
    return None


class NativeModel:
    """The robot's dynamics and the ground in the compiled library (one per simulator).

    Args:
        model: The robot's Pinocchio model: a planar root joint and two revolute-Z joints.
        edges: Terrain riser abscissae [m].
        heights: Terrain heights [m], one more than ``edges``.

    Raises:
        NativeUnavailable: The library is missing, or the model is not of that shape.
    """

    def __init__(self, model: pin.Model, edges: np.ndarray, heights: np.ndarray) -> None:
        self.lib = load()
        kinds = [model.joints[j].shortname() for j in range(1, model.njoints)]
        if kinds != ["JointModelPlanar", "JointModelRZ", "JointModelRZ"]:
            raise NativeUnavailable(
                f"the native backend supports a planar root and two revolute-Z joints, "
                f"got {kinds}"
            )
        joints = np.zeros(6, dtype=np.intc)
        placements = np.zeros(36)
        inertias = np.zeros(39)
        for j in range(3):
            joints[2 * j] = model.parents[j + 1]
            joints[2 * j + 1] = 0 if j == 0 else 1
            placement = model.jointPlacements[j + 1]
            placements[12 * j : 12 * j + 9] = placement.rotation.reshape(-1)
            placements[12 * j + 9 : 12 * j + 12] = placement.translation
            inertia = model.inertias[j + 1]
            inertias[13 * j] = inertia.mass
            inertias[13 * j + 1 : 13 * j + 4] = inertia.lever
            inertias[13 * j + 4 : 13 * j + 13] = inertia.inertia.reshape(-1)
        gravity = np.array(model.gravity.linear, dtype=float)
        self._edges = np.ascontiguousarray(edges, dtype=float)
        self._heights = np.ascontiguousarray(heights, dtype=float)
        handle = self.lib.ph_new(
            joints.ctypes.data_as(ctypes.POINTER(ctypes.c_int)), _dptr(placements),
            _dptr(inertias), _dptr(gravity), _dptr(self._edges), len(self._edges),
            _dptr(self._heights),
        )
        if not handle:
            raise NativeUnavailable("the native library could not build the model")
        self.handle: ctypes.c_void_p | None = ctypes.c_void_p(handle)
        #: Held for the length of a run: the library keeps the run's state in the model.
        self.lock = threading.Lock()

    def __del__(self) -> None:
        handle = getattr(self, "handle", None)
        if handle is not None:
            self.lib.ph_free(handle)
            self.handle = None

    def aba(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, armature: np.ndarray | None = None
    ) -> np.ndarray:
        """Pinocchio's ABA through the library (for tests), with an optional armature."""
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (q, v, tau)]
        arm = np.zeros(5) if armature is None else np.ascontiguousarray(armature, dtype=float)
        out = np.zeros(5)
        self.lib.ph_aba(self.handle, *(_dptr(a) for a in arrays), _dptr(arm), _dptr(out))
        return out

    def error(self) -> str:
        """The library's last error message."""
        return self.lib.ph_error(self.handle).decode()


def schedule_header(schedule: object) -> np.ndarray:
    """The (SC_SIZE,) header array of a CommandSchedule (cached on the schedule)."""
    cached = schedule._native  # type: ignore[attr-defined]
    if cached is not None:
        return cached
    table = schedule.table  # type: ignore[attr-defined]
    header = np.zeros(SC_SIZE)
    header[SC_START] = schedule.start  # type: ignore[attr-defined]
    header[SC_STEP] = table.step
    header[SC_DURATION] = table.duration
    header[SC_N] = table.rows.shape[0]
    header[SC_KP : SC_KP + 3] = schedule.kp  # type: ignore[attr-defined]
    header[SC_KD : SC_KD + 3] = schedule.kd  # type: ignore[attr-defined]
    window = schedule.zmp_window  # type: ignore[attr-defined]
    if window is not None:
        header[SC_HAS_WINDOW] = 1.0
        header[SC_WLO], header[SC_WHI] = window
    sinkage = schedule.sinkage  # type: ignore[attr-defined]
    if sinkage is not None:
        header[SC_HAS_SINK] = 1.0
        header[SC_FX], header[SC_FY] = sinkage.foothold
        header[SC_LEVER_A], header[SC_LEVER_B] = sinkage.lever_a, sinkage.lever_b
    header[SC_VALID_UNTIL] = schedule.expires_at  # type: ignore[attr-defined]
    object.__setattr__(schedule, "_native", header)
    return header


def config_array(sim: object, floor: np.ndarray, mass: float, gravity: np.ndarray) -> np.ndarray:
    """The (C_SIZE,) configuration array of a Simulator (NaN: a disabled check)."""
    from pinhop.sim import simulator as S

    cfg = np.full(C_SIZE, math.nan)
    crit = sim.failure_criteria  # type: ignore[attr-defined]
    params = sim.ground.parameters  # type: ignore[attr-defined]
    robot = sim.robot.params  # type: ignore[attr-defined]
    cfg[C_DT_FLIGHT] = sim.dt_flight  # type: ignore[attr-defined]
    cfg[C_DT_STANCE] = sim.dt_stance  # type: ignore[attr-defined]
    cfg[C_LIFT_OFF] = sim.lift_off_clearance  # type: ignore[attr-defined]
    cfg[C_EVENT_TOL] = S.EVENT_TOLERANCE
    cfg[C_RISER_DEPTH] = S._RISER_DEPTH
    cfg[C_DIVERGED] = S._DIVERGED_SPEED
    for index, value in (
        (C_MIN_COG, crit.min_cog_height), (C_MAX_TILT, crit.max_body_tilt),
        (C_ZMP_TOL, crit.zmp_tolerance), (C_MAX_SLIP, crit.max_slip),
        (C_MAX_PEN, crit.max_penetration),
    ):
        if value is not None:
            cfg[index] = value
    cfg[C_TOE], cfg[C_HEEL] = robot.toe_length, robot.heel_length
    cfg[C_K], cfg[C_C], cfg[C_MU] = params.stiffness, params.damping, params.friction
    cfg[C_KT], cfg[C_CT] = params.tangential_stiffness, params.tangential_damping
    cfg[C_PROJECTION] = 1.0 if sim.flight_projection else 0.0  # type: ignore[attr-defined]
    cfg[C_FLOOR : C_FLOOR + 5] = floor
    cfg[C_MASS] = mass
    cfg[C_GX], cfg[C_GY] = gravity[:2]
    return cfg


def check_supported(sim: object, controller: object) -> None:
    """Raise :class:`ConfigurationError` when the native backend cannot run this setup."""
    problems = []
    if getattr(sim, "integrator_name", None) != "implicit":
        problems.append("it runs the linearly implicit integrator only")
    if getattr(sim, "control_period", None) is not None:
        problems.append("it calls the controller at every step (control_period None)")
    if terrain_profile(sim.ground.terrain) is None:  # type: ignore[attr-defined]
        problems.append("it supports FlatTerrain and StepTerrain only")
    if not callable(getattr(controller, "schedule", None)):
        problems.append("the controller must provide schedule() (a ScheduledController)")
    if problems:
        raise ConfigurationError("backend 'native' cannot run this: " + "; ".join(problems))
