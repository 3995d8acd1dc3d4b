"""The flight planner's passes and final check through the compiled kernels.

:func:`~pinhop.planning.flight.passes.iterate` (the theta3dot_td iteration of section 3.2.3)
and :func:`~pinhop.planning.flight.planner.check_numbers` (the final plan on its check grid)
are the reference; ``pinhop/native/src/planner.cpp`` and ``planner_check.cpp`` do the same
arithmetic in scalar C, both in one ``pk_flight_plan`` call per plan. :class:`CompiledPasses`
packs a :class:`~pinhop.planning.flight.passes.FlightProblem` for it and unpacks the
:class:`~pinhop.planning.flight.passes.PassResult`, the history and the check's numbers.

Every operation is the Python's, in its order. The quintics' values at the quadrature nodes
are a small matrix product that numpy hands to BLAS; the kernel sums it as OpenBLAS's x86-64
kernels do (one fused multiply-add per term, in order), so on such a machine every pass, and
so the plan's trajectories, equal the Python's to the bit (3,000 random requests: the same
plans and the same errors word for word). The check grid's products (numpy's matrix-vector
kernels) are summed term by term: the foot's extremes agree to round-off (~1e-15 m). A BLAS
that sums otherwise leaves round-off differences, which the tests
(``tests/planning/test_compiled_passes.py``) allow. Errors are the Python path's: the kernel
reports the typed failures (a non-finite pass, the three pull-up failures, no convergence)
with the numbers their messages need, and where Python would raise something else (math's
domain error for cos(inf), a division by zero) the Python passes and check run instead.
"""

from __future__ import annotations

import ctypes
import struct
import threading
from collections.abc import Callable
from functools import cache
from typing import Any

from pinhop.errors import InfeasibleHopError
from pinhop.planning.flight.grids import (
    CHECK_INTEGRATION,
    CHECK_POINTS,
    CHECK_POWERS,
    CHECK_S,
    ClearanceProfile,
)
from pinhop.planning.flight.inputs import FlightSettings, Update, Zeta3Star
from pinhop.planning.flight.outputs import FlightPass
from pinhop.planning.flight.passes import (
    FlightProblem,
    PassResult,
    iterate,
    not_converged_error,
    not_finite_error,
)
from pinhop.planning.pullup import b1_zero_error, knee_flip_error, no_root_error

#: Codes pk_flight_iterate returns (planner.cpp).
_NOT_FINITE, _B1_ZERO, _NO_ROOT, _KNEE_FLIPS, _NOT_CONVERGED, _FALLBACK = -1, -2, -3, -4, -5, -9
#: The problem array: T, both ends (18 each), forcing 4, shapes 6, take-off and touch-down
#: rates (6 each), pull-up 5, quadrature constants 6 (70, ``pk_flight_problem_size``); then
#: theta3dot_td of pass 1, the tolerance, and the check's theta3^to, Y_G^to, T Ydot_G^to,
#: g T^2 / 2, levers a, b, c and T.
_PROBLEM = struct.Struct("80d")
_PROBLEM_CORE = 70
#: Most passes the kernel records; a longer iteration runs in Python.
HISTORY_CAPACITY = 256
_MAX_NODES = 64  # planner.cpp kMaxNodes
_MAX_CHECK = 256  # planner.cpp kMaxCheck
_RESULT = 22  # w, mu, residual, theta3_real, two quintics, K12, K23, the four star values
_DETAIL = _RESULT + _MAX_NODES  # where the error's numbers start (8), then the check's (8)
_CHECK = _DETAIL + 8
_HISTORY = _CHECK + 8

_CHECK_NUMBERS = struct.Struct("8d")

Plan = tuple[PassResult, list[FlightPass], tuple[float, ...]]


@cache
def _doubles_struct(count: int) -> struct.Struct:
    """The struct of ``count`` doubles (reads the kernel's output in one call)."""
    return struct.Struct(f"{count}d")


def _profile_numbers(profile: ClearanceProfile) -> list[float]:
    """The evaluation matrix (row-major), star weights, (f, df, w) per node and W*."""
    corrected = [x for node in profile.corrected_nodes for x in node]
    return [*profile.evaluation.ravel().tolist(), *profile.star_weights, *corrected,
            *profile.w_star]


def _grid_numbers(profile: ClearanceProfile) -> list[float]:
    """The check grid: its size, s^0..s^5 per point, f, the integration matrix, s."""
    f_check = profile.check[4 * CHECK_POINTS:5 * CHECK_POINTS, 12]  # the zeta12 rows' K12
    return [float(CHECK_POINTS), *CHECK_POWERS.ravel().tolist(), *f_check.tolist(),
            *CHECK_INTEGRATION.ravel().tolist(), *CHECK_S.tolist()]


def _doubles(numbers: list[float]) -> Any:
    """A ctypes array holding ``numbers``."""
    return (ctypes.c_double * len(numbers))(*numbers)


class CompiledPasses:
    """The passes and the check of one plan in one kernel call (buffers made once).

    Args:
        library: The kernels library (``pinhop.native.kernels()``).

    Raises:
        ImportError: The library's flight problem is laid out differently (a stale build).
    """

    def __init__(self, library: Any) -> None:
        for name in ("pk_flight_iterate", "pk_flight_plan"):
            fn = getattr(library, name)
            fn.restype = ctypes.c_int64
            fn.argtypes = (ctypes.c_void_p,) * (4 if name == "pk_flight_iterate" else 5)
        size = library.pk_flight_problem_size
        size.restype = ctypes.c_int64
        size.argtypes = ()
        if size() != _PROBLEM_CORE or CHECK_POINTS > _MAX_CHECK:
            raise ImportError("the kernels library's flight problem layout is not this one")
        self._iterate_fn = library.pk_flight_iterate
        self._plan_fn = library.pk_flight_plan
        self._problem = ctypes.create_string_buffer(_PROBLEM.size)
        self._sizes = (ctypes.c_int64 * 5)()
        self._out = (ctypes.c_double * (_HISTORY + 3 * HISTORY_CAPACITY))()
        self._addresses = (
            ctypes.addressof(self._problem), ctypes.addressof(self._sizes),
            ctypes.addressof(self._out),
        )
        #: Packed profiles and check grids by s* (they depend on s* only), ctypes arrays.
        self._profiles: dict[float, tuple[Any, Any, int, int]] = {}
        #: One set of buffers: a thread packs, calls (ctypes lets go of the GIL) and unpacks
        #: under this lock.
        self._lock = threading.Lock()

    def _packed(self, profile: ClearanceProfile) -> tuple[Any, Any, int, int]:
        """The packed ``profile`` and check grid and their addresses (a bounded cache)."""
        found = self._profiles.get(profile.s_star)
        if found is None:
            if len(self._profiles) >= 64:
                self._profiles.clear()
            prof, grid = _doubles(_profile_numbers(profile)), _doubles(_grid_numbers(profile))
            found = self._profiles[profile.s_star] = (
                prof, grid, ctypes.addressof(prof), ctypes.addressof(grid)
            )
        return found

    def _fits(self, flight: FlightProblem, settings: FlightSettings) -> bool:
        """Whether the kernel's buffers hold this problem (else the Python passes run)."""
        prof = flight.profile
        return (prof.nodes <= _MAX_NODES and prof.star_nodes <= _MAX_NODES
                and settings.pass_limit <= HISTORY_CAPACITY)

    def _pack(
        self, flight: FlightProblem, settings: FlightSettings, w: float,
        cog_takeoff: tuple[float, float, float],
    ) -> None:
        """Write the problem, its sizes and the check's numbers into the buffers."""
        prof = flight.profile
        sizes = self._sizes
        sizes[0], sizes[1], sizes[2] = prof.nodes, prof.star_nodes, settings.pass_limit
        sizes[3] = settings.zeta3_star == Zeta3Star.PREVIOUS
        sizes[4] = settings.update == Update.SECANT
        T = flight.T
        yg_o, yd_o, g = cog_takeoff
        fo, fd = flight.forcing
        a, b, c = flight.pullup[:3]
        _PROBLEM.pack_into(
            self._problem, 0, T, *flight.takeoff.numbers, *flight.touchdown.numbers, *fo, *fd,
            *flight.shapes, *flight.takeoff_rates, *flight.touchdown_rates, *flight.pullup,
            *flight.quadrature, w, settings.tolerance,
            flight.shapes[2], yg_o, yd_o * T, 0.5 * g * T * T, a, b, c, T,
        )

    def iterate(
        self, flight: FlightProblem, settings: FlightSettings, w: float
    ) -> tuple[PassResult, list[FlightPass]]:
        """As :func:`~pinhop.planning.flight.passes.iterate`, through ``pk_flight_iterate``."""
        if not self._fits(flight, settings):
            return iterate(flight, settings, w)
        with self._lock:
            self._pack(flight, settings, w, (0.0, 0.0, 0.0))
            problem, sizes, out = self._addresses
            code = self._iterate_fn(problem, self._packed(flight.profile)[2], sizes, out)
            if code == _FALLBACK:
                return iterate(flight, settings, w)
            return self._unpacked(code, flight, settings)

    def plan(
        self,
        flight: FlightProblem,
        settings: FlightSettings,
        w: float,
        cog_takeoff: tuple[float, float, float],
        python: Callable[[FlightProblem, FlightSettings, float, tuple[float, float, float]], Plan],
    ) -> Plan:
        """The passes and ``check_numbers`` of the planner in one ``pk_flight_plan`` call.

        Args:
            flight: The plan's problem.
            settings: The iteration's settings.
            w: theta3dot_td of the first pass [rad/s].
            cog_takeoff: (Y_G, Ydot_G, g) at take-off [m, m/s, m/s^2].
            python: The Python passes and check, run where the kernel defers to them.

        Returns:
            The last pass, the history and the check's numbers.
        """
        if not self._fits(flight, settings):
            return python(flight, settings, w, cog_takeoff)
        with self._lock:
            self._pack(flight, settings, w, cog_takeoff)
            problem, sizes, out = self._addresses
            _, _, prof, grid = self._packed(flight.profile)
            code = self._plan_fn(problem, prof, sizes, grid, out)
            if code == _FALLBACK:
                return python(flight, settings, w, cog_takeoff)
            result, history = self._unpacked(code, flight, settings)
            return result, history, _CHECK_NUMBERS.unpack_from(self._out, 8 * _CHECK)

    def _unpacked(
        self, code: int, flight: FlightProblem, settings: FlightSettings
    ) -> tuple[PassResult, list[FlightPass]]:
        """The last pass and the history from the buffers, or the error ``code`` names."""
        out = self._out
        if code < 0:
            raise _error(code, out[_DETAIL:_DETAIL + 8], flight, settings)
        v = _doubles_struct(_RESULT + flight.profile.nodes).unpack_from(out)
        result = PassResult(
            v[0], v[1], v[2], v[3], (v[4:10], v[10:16]), (v[16], v[17]), list(v[_RESULT:]),
            (v[18], v[19], v[20], v[21]),
        )
        flat = _doubles_struct(3 * code).unpack_from(out, 8 * _HISTORY)
        return result, list(map(FlightPass, flat[0::3], flat[1::3], flat[2::3]))


def _error(
    code: int, detail: list[float], flight: FlightProblem, settings: FlightSettings
) -> InfeasibleHopError:
    """The typed error of a failed call, worded as the Python passes word it."""
    if code == _NOT_CONVERGED:
        return not_converged_error(settings.pass_limit, detail[0], settings.tolerance)
    if code == _NOT_FINITE:
        return not_finite_error(int(detail[0]), detail[1])
    if code == _B1_ZERO:
        return b1_zero_error()
    if code == _NO_ROOT:
        return no_root_error(flight.pullup[0], flight.pullup[1], detail[0])
    if code == _KNEE_FLIPS:
        return knee_flip_error(detail[1:1 + int(detail[0])], flight.pullup[4])
    raise RuntimeError(f"the flight kernel returned the unknown code {code}")


def load_compiled_passes() -> CompiledPasses | None:
    """Compiled passes over the kernels library, or None when it is not built."""
    try:
        from pinhop.native import kernels
    except ImportError:
        return None
    library = kernels()
    if library is None or not hasattr(library, "pk_flight_plan"):
        return None
    return CompiledPasses(library)
