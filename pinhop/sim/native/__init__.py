"""The compiled physics step (``src/``) and its ctypes binding.

The C++ under ``pinhop/sim/native/src/`` is the one implementation of the simulator's
continuous dynamics: the ground over a piecewise-linear terrain (``ground.h``, the pivoting
foot ``pivot.h``), the linearly implicit step and the explicit Euler baseline
(``integrator.h``), the flight projection (``projection.h``), the event location
(``events.h``, ``step.h``), the actuator law with the drives' limits (``actuator.h``), the
failure criteria (``failure.h``), and the loop that runs them until something discrete
needs Python (``loop.h``), one concept per file, compiled as one translation unit
(``api.cpp``, the C API, includes them). :mod:`pinhop.sim.backends.compiled` drives it.
This module only loads the library, checks its boundary against
:mod:`pinhop.sim.native.layout` (every field's name, offset, type and count, every
structure's size, the enums) and wraps its two objects: :class:`NativeModel` (Pinocchio's
Model and the terrain, immutable) and :class:`NativeRun` (one run's Data and state: runs on
one model need no lock).

The library is built by ``pip install`` (the build hook compiles ``src/*.cpp``; see
:mod:`pinhop.native.build`). :func:`load` returns it, or raises
:class:`NativeUnavailable` saying why (no compiler at install time, a stale build: the
hash of ``src/`` differs from the one it was built from, a boundary mismatch).
"""

from __future__ import annotations

import ctypes
import functools
import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from pinhop.errors import PinhopError
from pinhop.native.build import FASTLOOP
from pinhop.sim.native import layout

ABI_VERSION = layout.ABI_VERSION


class NativeUnavailable(PinhopError):
    """The compiled library cannot be used here (the message says why)."""


def _structure(name: str) -> type[ctypes.Structure]:
    fields = []
    for field, kind, count in layout.STRUCTS[name]:
        ctype = getattr(ctypes, layout.TYPES[kind][1])
        fields.append((field, ctype * count if count > 1 else ctype))
    return type(name, (ctypes.Structure,), {"_fields_": fields})


#: ctypes mirrors of the generated structures.
PhConfig = _structure("PhConfig")
PhState = _structure("PhState")
PhSource = _structure("PhSource")
PhLog = _structure("PhLog")
STRUCTURES = {"PhConfig": PhConfig, "PhState": PhState, "PhSource": PhSource, "PhLog": PhLog}

_double_p = ctypes.POINTER(ctypes.c_double)
#: A terrain callback, ``double f(double x)`` (height or slope).
TERRAIN_FN = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_double)


def _declare(lib: ctypes.CDLL) -> None:
    p, i, d, vp, cp = _double_p, ctypes.c_int, ctypes.c_double, ctypes.c_void_p, ctypes.c_char_p
    lib.ph_abi_version.restype = i
    lib.ph_source_hash.restype = cp
    lib.ph_field.argtypes = [i, ctypes.POINTER(cp), ctypes.POINTER(cp),
                             ctypes.POINTER(ctypes.c_long), ctypes.POINTER(cp),
                             ctypes.POINTER(i)]
    lib.ph_field.restype = i
    lib.ph_struct.argtypes = [i, ctypes.POINTER(cp), ctypes.POINTER(ctypes.c_long)]
    lib.ph_struct.restype = i
    lib.ph_enum.argtypes = [i, ctypes.POINTER(cp), ctypes.POINTER(i)]
    lib.ph_enum.restype = i
    lib.ph_model_new.argtypes = [ctypes.POINTER(i), p, p, p, i, p, p, p, p]
    lib.ph_model_new.restype = vp
    lib.ph_model_free.argtypes = [vp]
    lib.ph_model_free.restype = None
    lib.ph_model_terrain_callbacks.argtypes = [vp, TERRAIN_FN, TERRAIN_FN]
    lib.ph_model_terrain_callbacks.restype = None
    lib.ph_cog_estimate.argtypes = [vp, p, p]
    lib.ph_cog_estimate.restype = None
    lib.ph_run_new.argtypes = [vp]
    lib.ph_run_new.restype = vp
    lib.ph_run_free.argtypes = [vp]
    lib.ph_run_free.restype = None
    lib.ph_run_config.argtypes = [vp, ctypes.POINTER(PhConfig)]
    lib.ph_run_config.restype = None
    lib.ph_error.argtypes = [vp]
    lib.ph_error.restype = cp
    lib.ph_start.argtypes = [vp, ctypes.POINTER(PhState)]
    lib.ph_start.restype = None
    lib.ph_run.argtypes = [vp, ctypes.POINTER(PhState), ctypes.POINTER(PhSource),
                           ctypes.POINTER(PhLog), d]
    lib.ph_run.restype = i
    lib.ph_aba.argtypes = [vp, p, p, p, p, i, p]
    lib.ph_aba.restype = None
    lib.ph_push_generalized.argtypes = [vp, p, ctypes.c_int, p, p, p]
    lib.ph_push_generalized.restype = None
    lib.ph_ground_force.argtypes = [vp, p, p, p, p]
    lib.ph_ground_force.restype = None
    lib.ph_ground_linearize.argtypes = [vp, p, p, p, d, p]
    lib.ph_ground_linearize.restype = None
    lib.ph_ground_support.argtypes = [vp, d, d, i, p]
    lib.ph_ground_support.restype = None
    lib.ph_pivot_force.argtypes = [vp, p, p, p, p]
    lib.ph_pivot_force.restype = None
    lib.ph_step.argtypes = [vp, p, p, p, p, d, p, p]
    lib.ph_step.restype = None
    lib.ph_project.argtypes = [vp, d, p, p, d, p, p, p, p]
    lib.ph_project.restype = None
    lib.ph_locate.argtypes = [vp, ctypes.POINTER(PhState), p, d, i, p]
    lib.ph_locate.restype = i
    lib.ph_actuator_law.argtypes = [vp, ctypes.POINTER(PhState), ctypes.POINTER(PhSource), d, p]
    lib.ph_actuator_law.restype = None


def compiled_fields(lib: ctypes.CDLL) -> list[tuple[str, str, int, str, int]]:
    """The library's field table: ``(structure, field, offset, type, count)`` per field."""
    out = []
    index = 0
    structure, name, kind = ctypes.c_char_p(), ctypes.c_char_p(), ctypes.c_char_p()
    offset, count = ctypes.c_long(), ctypes.c_int()
    while lib.ph_field(index, ctypes.byref(structure), ctypes.byref(name), ctypes.byref(offset),
                       ctypes.byref(kind), ctypes.byref(count)):
        out.append((structure.value.decode(), name.value.decode(), offset.value,  # type: ignore[union-attr]
                    kind.value.decode(), count.value))  # type: ignore[union-attr]
        index += 1
    return out


def expected_fields() -> list[tuple[str, str, int, str, int]]:
    """The same table from :mod:`layout` through the ctypes structures."""
    return [
        (struct, field, getattr(STRUCTURES[struct], field).offset, kind, count)
        for struct, field, kind, count in layout.describe()
    ]


def boundary_mismatch(lib: ctypes.CDLL) -> str | None:
    """Why the library's boundary differs from :mod:`layout` (None: it matches everywhere)."""
    built, expected = compiled_fields(lib), expected_fields()
    for index, (have, want) in enumerate(zip(built, expected, strict=False)):
        if have != want:
            return (f"field {index}: the library has {have[0]}.{have[1]} at offset {have[2]} "
                    f"({have[3]} x {have[4]}), layout.py {want[0]}.{want[1]} at offset {want[2]} "
                    f"({want[3]} x {want[4]})")
    if len(built) != len(expected):
        return f"the library has {len(built)} fields, layout.py {len(expected)}"
    name, size = ctypes.c_char_p(), ctypes.c_long()
    index = 0
    while lib.ph_struct(index, ctypes.byref(name), ctypes.byref(size)):
        struct = name.value.decode()  # type: ignore[union-attr]
        if struct not in STRUCTURES or ctypes.sizeof(STRUCTURES[struct]) != size.value:
            return f"structure {struct}: {size.value} bytes in the library"
        index += 1
    if index != len(STRUCTURES):
        return f"the library has {index} structures, layout.py {len(STRUCTURES)}"
    enums = compiled_enums(lib)
    if enums != layout.ENUMS:
        for enum in sorted(set(enums) | set(layout.ENUMS)):
            if enums.get(enum) != layout.ENUMS.get(enum):
                return (f"enum {enum} is {enums.get(enum)} in the library, "
                        f"{layout.ENUMS.get(enum)} in layout.py")
    return None


def compiled_enums(lib: ctypes.CDLL) -> dict[str, int]:
    """The library's enums (return codes, modes, event kinds, failures) by name."""
    out = {}
    name, value = ctypes.c_char_p(), ctypes.c_int()
    index = 0
    while lib.ph_enum(index, ctypes.byref(name), ctypes.byref(value)):
        out[name.value.decode()] = value.value  # type: ignore[union-attr]
        index += 1
    return out


def source_hash() -> str:
    """The hash a current build of the library carries (its sources, layout and flags)."""
    return FASTLOOP.source_hash()


@functools.cache
def _load() -> ctypes.CDLL | str:
    path = FASTLOOP.path
    if not path.is_file():
        return (
            f"the native library {path.name} was not built (pip install needs a C++17 "
            "compiler; `python -m pinhop.native.build` builds it in a source checkout)"
        )
    try:
        lib = ctypes.CDLL(str(path))
        lib.ph_abi_version.restype = ctypes.c_int
        version = lib.ph_abi_version()
        if version != ABI_VERSION:
            return f"the native library {path} has ABI {version}, expected {ABI_VERSION}"
        _declare(lib)
    except (OSError, AttributeError) as exc:
        return f"the native library {path} does not load: {exc}"
    built = lib.ph_source_hash().decode()
    if FASTLOOP.has_sources() and built != source_hash():
        return (
            f"the native library {path.name} is stale (built from source {built}, the source "
            f"is now {source_hash()}): reinstall (`make install`) or run "
            "`python -m pinhop.native.build`"
        )
    mismatch = boundary_mismatch(lib)
    if mismatch is not None:
        return f"the native library {path.name} does not match layout.py: {mismatch}"
    return lib


def load() -> ctypes.CDLL:
    """The compiled library.

    Raises:
        NativeUnavailable: It was not built, does not load, is stale, or its boundary
            differs from :mod:`pinhop.sim.native.layout`.
    """
    lib = _load()
    if isinstance(lib, str):
        raise NativeUnavailable(lib)
    return lib


def available() -> bool:
    """True when :func:`load` succeeds."""
    return not isinstance(_load(), str)


def unavailable_reason() -> str | None:
    """Why the library is unavailable, None when it is available."""
    lib = _load()
    return lib if isinstance(lib, str) else None


def dptr(array: np.ndarray) -> ctypes._Pointer:  # type: ignore[type-arg]
    """A ``double*`` to ``array``'s data, which must be C-contiguous float64 (checked)."""
    return ctypes.cast(address(array, np.float64), _double_p)


def address(array: np.ndarray, dtype: type = np.float64) -> int:
    """The address of ``array``'s data, which must be C-contiguous of ``dtype`` (checked)."""
    if array.dtype != dtype or not array.flags.c_contiguous:
        raise TypeError(f"native: expected a C-contiguous {np.dtype(dtype)} array, got "
                        f"{array.dtype} (contiguous: {array.flags.c_contiguous})")
    return int(array.ctypes.data)


def model_key(model: pin.Model, pieces: Sequence[np.ndarray]) -> tuple:
    """What a :class:`NativeModel` is built from: rebuild when it changes."""
    parts = [np.asarray(model.gravity.linear, dtype=float), *pieces]
    for j in range(1, model.njoints):
        parts.append(model.jointPlacements[j].homogeneous.reshape(-1))
        inertia = model.inertias[j]
        parts.append(np.concatenate([[inertia.mass], inertia.lever, inertia.inertia.reshape(-1)]))
    return tuple(np.concatenate([np.ravel(p) for p in parts]).tolist())


class NativeModel:
    """The robot's dynamics and the terrain in the compiled library (immutable).

    Args:
        model: The robot's Pinocchio model: a planar root joint and two revolute-Z joints.
        edges: Abscissae between the terrain's pieces [m], strictly increasing (n - 1).
        ref: Reference abscissa of each piece [m] (n).
        base: Height of each piece at its reference abscissa [m] (n).
        slope: Slope of each piece [-] (n).
        terrain: Optional terrain with ``height(x)`` and ``slope(x)`` evaluated through
            callbacks instead of the pieces (any profile; a Python call per evaluation).
            An exception it raises is kept in :attr:`callback_errors` (the run raises it
            when the library returns) and the callback answers NaN.

    Raises:
        NativeUnavailable: The library is missing, or the model is not of that shape.
    """

    def __init__(
        self,
        model: pin.Model,
        edges: np.ndarray,
        ref: np.ndarray,
        base: np.ndarray,
        slope: np.ndarray,
        terrain: object = None,
    ) -> None:
        self.lib = load()
        #: Exceptions raised by the terrain's callbacks, oldest first.
        self.callback_errors: list[Exception] = []
        kinds = [model.joints[j].shortname() for j in range(1, model.njoints)]
        if kinds != ["JointModelPlanar", "JointModelRZ", "JointModelRZ"]:
            raise NativeUnavailable(
                f"the compiled step supports a planar root and two revolute-Z joints, "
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
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (edges, ref, base, slope)]
        n = len(arrays[1])
        if n < 1 or len(arrays[0]) != n - 1 or len(arrays[2]) != n or len(arrays[3]) != n:
            raise NativeUnavailable(f"a terrain profile of {n} pieces needs {n - 1} edges")
        # a zero-length edge array still needs a valid pointer
        edges_buffer = arrays[0] if len(arrays[0]) else np.zeros(1)
        handle = self.lib.ph_model_new(
            joints.ctypes.data_as(ctypes.POINTER(ctypes.c_int)), dptr(placements),
            dptr(inertias), dptr(gravity), n, dptr(edges_buffer), dptr(arrays[1]),
            dptr(arrays[2]), dptr(arrays[3]),
        )
        if not handle:
            raise NativeUnavailable("the native library could not build the model")
        self.handle: int | None = handle
        self._callbacks: tuple[object, ...] = ()
        if terrain is not None:
            errors = self.callback_errors

            def wrap(fn):  # noqa: ANN001, ANN202 - a ctypes callback
                def call(x: float) -> float:
                    try:
                        return float(fn(x))
                    except Exception as exc:  # noqa: BLE001 - re-raised by the run
                        errors.append(exc)
                        return math.nan

                return TERRAIN_FN(call)

            height, slope_fn = wrap(terrain.height), wrap(terrain.slope)  # type: ignore[attr-defined]
            self._callbacks = (terrain, height, slope_fn)  # alive as long as the model
            self.lib.ph_model_terrain_callbacks(handle, height, slope_fn)

    def cog_estimate(self, q: np.ndarray) -> tuple[float, float, float]:
        """The compiled step's cheap COG at ``q`` (the low-COG check's first look).

        Returns:
            (x, y, error): the COG [m] and its largest distance from Pinocchio's measured
            when the model was built [m] (inf: the check never uses it).
        """
        out = np.zeros(3)
        self.lib.ph_cog_estimate(self.handle, dptr(np.ascontiguousarray(q, dtype=float)),
                                 dptr(out))
        return float(out[0]), float(out[1]), float(out[2])

    def __del__(self) -> None:
        handle = getattr(self, "handle", None)
        if handle is not None:
            self.lib.ph_model_free(handle)
            self.handle = None


class NativeRun:
    """One run on a :class:`NativeModel`: its own Pinocchio Data, settings and state.

    Args:
        model: The compiled model (kept alive by the run).
        config: The run's settings.
    """

    def __init__(self, model: NativeModel, config: ctypes.Structure) -> None:
        self.model = model
        self.lib = model.lib
        handle = self.lib.ph_run_new(model.handle)
        if not handle:
            raise NativeUnavailable("the native library could not allocate a run")
        self.handle: int | None = handle
        self.config = config
        self.lib.ph_run_config(handle, ctypes.byref(config))

    def __del__(self) -> None:
        handle = getattr(self, "handle", None)
        if handle is not None:
            self.lib.ph_run_free(handle)
            self.handle = None

    def error(self) -> str:
        """The library's last error message for this run."""
        return self.lib.ph_error(self.handle).decode()

    # -- primitives (the oracle tests call these) -------------------------------------

    def aba(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, armature: np.ndarray | None = None,
        reference: bool = False,
    ) -> np.ndarray:
        """The step's ABA through the library, with an optional armature.

        ``reference=True``: Pinocchio's own ``aba`` compiled in the library (the step's
        trimmed copy must equal it bit for bit).
        """
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (q, v, tau)]
        arm = np.zeros(5) if armature is None else np.ascontiguousarray(armature, dtype=float)
        out = np.zeros(5)
        self.lib.ph_aba(self.handle, *(dptr(a) for a in arrays), dptr(arm), int(reference),
                        dptr(out))
        return out

    def push_generalized(
        self, q: np.ndarray, joint: int, point: np.ndarray, force: np.ndarray
    ) -> np.ndarray:
        """The generalized force (nv,) of an external force (world axes) at a body's point."""
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (q, point, force)]
        out = np.zeros(5)
        self.lib.ph_push_generalized(self.handle, dptr(arrays[0]), int(joint), dptr(arrays[1]),
                                     dptr(arrays[2]), dptr(out))
        return out

    def ground_force(self, foot: np.ndarray, velocity: np.ndarray, anchor: np.ndarray
                     ) -> np.ndarray:
        """The ground at a foot state.

        Returns:
            (fx, fy, normal, tangential, penetration, normal_trial, tangential_trial,
            sliding, nx, ny, tx, ty).
        """
        out = np.zeros(12)
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (foot, velocity, anchor)]
        self.lib.ph_ground_force(self.handle, *(dptr(a) for a in arrays), dptr(out))
        return out

    def ground_linearize(self, foot: np.ndarray, velocity: np.ndarray, anchor: np.ndarray,
                         slide_sign: float = 0.0) -> np.ndarray:
        """(f 2, stiffness 2 x 2, damping 2 x 2) of the ground's linearisation at a state."""
        out = np.zeros(10)
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (foot, velocity, anchor)]
        self.lib.ph_ground_linearize(self.handle, *(dptr(a) for a in arrays), slide_sign,
                                     dptr(out))
        return out

    def ground_support(self, x: float, y: float, stance: bool) -> np.ndarray:
        """(h, slope, behind, ahead) of the ground under the sole, the ankle at (x, y)."""
        out = np.zeros(4)
        self.lib.ph_ground_support(self.handle, float(x), float(y), int(stance), dptr(out))
        return out

    def pivot_force(self, foot: np.ndarray, velocity: np.ndarray, pivot: np.ndarray
                    ) -> np.ndarray:
        """A pivoting foot's force (12, as ground_force) and linearisation (10).

        Args:
            foot: Ankle position [m].
            velocity: Ankle velocity [m/s].
            pivot: (P_x, P_y, rest length, ankle torque, n_x, n_y).
        """
        out = np.zeros(22)
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (foot, velocity, pivot)]
        self.lib.ph_pivot_force(self.handle, *(dptr(a) for a in arrays), dptr(out))
        return out

    def step(self, q: np.ndarray, v: np.ndarray, law: np.ndarray,
             linearization: np.ndarray | None, step: float) -> tuple[np.ndarray, np.ndarray]:
        """One integrator step (law: torque, kp, kd, rate, 5 each)."""
        q_out, v_out = np.zeros(6), np.zeros(5)
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (q, v, law)]
        lin = None if linearization is None else dptr(
            np.ascontiguousarray(linearization, dtype=float))
        self.lib.ph_step(self.handle, *(dptr(a) for a in arrays), lin, step, dptr(q_out),
                         dptr(v_out))
        return q_out, v_out

    def project(self, t0: float, q0: np.ndarray, v0: np.ndarray, t: float, q: np.ndarray,
                v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(q, v)`` at ``t`` projected onto the invariants of the flight from (t0, q0, v0)."""
        q_out, v_out = np.zeros(6), np.zeros(5)
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (q0, v0, q, v)]
        self.lib.ph_project(self.handle, t0, dptr(arrays[0]), dptr(arrays[1]), t,
                            dptr(arrays[2]), dptr(arrays[3]), dptr(q_out), dptr(v_out))
        return q_out, v_out

    def locate(self, state: ctypes.Structure, law: np.ndarray, step: float, kind: int
               ) -> float | None:
        """Step length of the event ``kind`` over a step from ``state`` (None: none)."""
        root = ctypes.c_double()
        ok = self.lib.ph_locate(self.handle, ctypes.byref(state),
                                dptr(np.ascontiguousarray(law, dtype=float)), step, kind,
                                ctypes.byref(root))
        return root.value if ok else None

    def actuator_law(self, state: ctypes.Structure, source: ctypes.Structure, elapsed: float
                     ) -> np.ndarray:
        """Torque, kp, kd, rate (5 each) and 3 saturation flags of the law at ``state``."""
        out = np.zeros(23)
        self.lib.ph_actuator_law(self.handle, ctypes.byref(state), ctypes.byref(source),
                                 elapsed, dptr(out))
        return out
