"""The record of a simulation run, and its npz file.

Schema (one row per integrator step, N rows; SI units, radians; world axes X forward, Y up):

=============  =========  ==================================================================
key            shape      meaning
=============  =========  ==================================================================
t              (N,)       time [s]
q              (N, 6)     Pinocchio configuration (X_F, Y_F, cos th1, sin th1, th12, th23)
v              (N, 5)     Pinocchio velocity ((vx, vy) of F in the lower-leg frame, th1dot,
                          th12dot, th23dot)
tau            (N, 5)     generalized torques applied, evaluated at the row's state
                          (index 2 = ankle torque on the lower leg, 0 in flight; 3 = knee;
                          4 = hip; the ground force is in ``grf``) [N m]
phase          (N,)       0 flight, 1 stance (the ground carries the foot)
com            (N, 2)     COG position (X_G, Y_G) [m]
vcom           (N, 2)     COG velocity [m/s]
mu_G           (N,)       angular momentum about the COG, counter-clockwise [kg m^2/s]
foot           (N, 2)     ankle point F (X_F, Y_F) [m]
grf            (N, 2)     ground reaction force R on the foot [N]
zmp            (N,)       ZMP ahead of the ankle, tau_A / R_y [m]; NaN where ``zmp_valid``
                          is False (flight, or R_y = 0)
zmp_valid      (N,)       bool mask of the rows where ``zmp`` is defined
saturated      (N, 3)     bool: the drive of (ankle, knee, hip) was at its torque-speed limit
                          (the ankle's torque is the ground's: always False)
event_time     (E,)       times of the contact events [s]
event_kind     (E,)       0 touch-down, 1 take-off
event_foot     (E, 2)     foot position at the event [m]
failure_time   ()         time of the failure [s], NaN when the run did not fail
failure_kind   ()         short failure code ('' when none): fell, tipped, slipped, ...
failure_reason ()         the failure's message ('' when none)
meta_json      ()         JSON text: integrator, steps, ground parameters, ...
=============  =========  ==================================================================
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pinhop.atomic import write_npz_atomic
from pinhop.errors import SimulationError
from pinhop.model.analytic import angular_momentum
from pinhop.model.robot import RobotParameters
from pinhop.sim.native.layout import ENUMS
from pinhop.validation import check_types

TOUCHDOWN = ENUMS["EVENT_TOUCHDOWN"]
TAKEOFF = ENUMS["EVENT_TAKEOFF"]
EVENT_NAMES = {TOUCHDOWN: "touch-down", TAKEOFF: "take-off"}


@dataclass(frozen=True)
class ContactEvent:
    """A touch-down or take-off.

    Attributes:
        time: Time of the event [s].
        kind: :data:`TOUCHDOWN` or :data:`TAKEOFF`.
        foot: Foot position at the event [m], shape (2,).
    """

    time: float
    kind: int
    foot: np.ndarray

    @property
    def name(self) -> str:
        """'touch-down' or 'take-off'."""
        return EVENT_NAMES[self.kind]


@dataclass(frozen=True)
class FailureReport:
    """Why and when a run stopped early.

    Attributes:
        time: Time of the failure [s].
        kind: Short code: 'fell', 'tipped', 'slipped', 'penetration', 'riser', 'diverged',
            'controller' (the controller raised a PinhopError, e.g. an unplannable hop).
        reason: Human-readable message with the offending values.
    """

    time: float
    kind: str
    reason: str

    def __str__(self) -> str:
        return f"t = {self.time:.4f} s: {self.kind}: {self.reason}"


_ROW_FIELDS: dict[str, tuple[int, ...]] = {
    "t": (),
    "q": (6,),
    "v": (5,),
    "tau": (5,),
    "phase": (),
    "com": (2,),
    "vcom": (2,),
    "mu_G": (),
    "foot": (2,),
    "grf": (2,),
    "zmp": (),
    "zmp_valid": (),
    "saturated": (3,),
}
_DTYPES = {"phase": np.int8, "zmp_valid": np.bool_, "saturated": np.bool_}
#: Row keys a log file must have (``saturated`` came later: older files get False).
_REQUIRED = tuple(name for name in _ROW_FIELDS if name != "saturated")


def _no_saturation() -> np.ndarray:
    return np.zeros((0, 3), dtype=np.bool_)


@dataclass(frozen=True)
class SimulationLog:
    """A finished record (see the module docstring for the schema)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    phase: np.ndarray
    com: np.ndarray
    vcom: np.ndarray
    mu_G: np.ndarray  # noqa: N815 - the paper's symbol
    foot: np.ndarray
    grf: np.ndarray
    zmp: np.ndarray
    zmp_valid: np.ndarray
    saturated: np.ndarray = field(default_factory=_no_saturation)
    events: tuple[ContactEvent, ...] = ()
    failure: FailureReport | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def event_times(self, kind: int) -> np.ndarray:
        """Times [s] of the events of one kind (:data:`TOUCHDOWN` or :data:`TAKEOFF`)."""
        return np.array([e.time for e in self.events if e.kind == kind])

    def to_arrays(self) -> dict[str, np.ndarray]:
        """All fields as arrays, under the schema's keys."""
        arrays = {name: getattr(self, name) for name in _ROW_FIELDS}
        arrays["event_time"] = np.array([e.time for e in self.events], dtype=float)
        arrays["event_kind"] = np.array([e.kind for e in self.events], dtype=np.int8)
        arrays["event_foot"] = np.array([e.foot for e in self.events], dtype=float).reshape(-1, 2)
        failure = self.failure
        arrays["failure_time"] = np.array(failure.time if failure else math.nan)
        arrays["failure_kind"] = np.array(failure.kind if failure else "")
        arrays["failure_reason"] = np.array(failure.reason if failure else "")
        arrays["meta_json"] = np.array(json.dumps(self.meta, sort_keys=True))
        return arrays

    def save(self, path: str | Path) -> Path:
        """Write the log to an npz file atomically (temporary file, then rename).

        Returns:
            The path written.
        """
        return write_npz_atomic(path, self.to_arrays())

    @classmethod
    def load(cls, path: str | Path) -> SimulationLog:
        """Read a log written by :meth:`save`.

        Raises:
            SimulationError: The file is missing or lacks a schema key.
        """
        path = Path(path)
        if not path.is_file():
            raise SimulationError(f"simulation log not found: {path}")
        with np.load(path, allow_pickle=False) as archive:
            missing = [k for k in (*_REQUIRED, "event_time", "meta_json") if k not in archive]
            if missing:
                raise SimulationError(f"{path}: not a pinhop simulation log (missing {missing})")
            rows = {name: archive[name] for name in _ROW_FIELDS if name in archive}
            rows.setdefault("saturated", np.zeros((len(rows["t"]), 3), dtype=np.bool_))
            events = tuple(
                ContactEvent(float(t), int(k), np.asarray(f))
                for t, k, f in zip(
                    archive["event_time"], archive["event_kind"], archive["event_foot"],
                    strict=True,
                )
            )
            failure = None
            if str(archive["failure_kind"]):
                failure = FailureReport(
                    float(archive["failure_time"]),
                    str(archive["failure_kind"]),
                    str(archive["failure_reason"]),
                )
            meta = json.loads(str(archive["meta_json"]))
        return cls(**rows, events=events, failure=failure, meta=meta)


_RECORDED = ("t", "q", "v", "tau", "phase", "foot", "grf", "zmp", "zmp_valid", "saturated")
#: A sink takes one chunk of consecutive complete rows under the schema's row keys.
Sink = Callable[[dict[str, np.ndarray]], None]


class LogRecorder:
    """Row buffers for a run; :meth:`finish` makes the :class:`SimulationLog`.

    Only the state, torques, contact and saturation are recorded per step; the COG position
    and velocity and the angular momentum are computed vectorised, per chunk or by
    :meth:`finish` (eqs. (1)-(3) of :mod:`pinhop.model.analytic`, which agree with
    Pinocchio's ``centerOfMass`` and ``computeCentroidalMomentum`` to 1e-15).

    Rows come in chunks of ``chunk_rows``: a backend that writes rows itself asks for the
    room up to the end of the current chunk (:meth:`writable`) and returns control to the
    recorder there (:meth:`commit`). With a ``sink``, each full chunk is handed to it (a
    dict of the schema's row keys, ``com``, ``vcom`` and ``mu_G`` included) and forgotten,
    so memory stays bounded; :meth:`finish` then flushes the rest to the sink and returns a
    log with empty rows (and the complete events, failure and meta).

    Args:
        capacity: Initial number of rows (the buffers double when full).
        sink: Optional consumer of chunks of rows.
        chunk_rows: Rows per chunk (>= 1).
    """

    def __init__(
        self, capacity: int = 4096, *, sink: Sink | None = None, chunk_rows: int = 65536
    ) -> None:
        check_types("LogRecorder", capacity=(capacity, int), chunk_rows=(chunk_rows, int),
                    sink=(sink, (Callable, type(None))))
        if int(chunk_rows) < 1:
            raise SimulationError(f"LogRecorder chunk_rows must be >= 1, got {chunk_rows}")
        self.chunk_rows = int(chunk_rows)
        self.sink = sink
        self._size = 0  # rows in the buffers
        self._flushed = 0  # rows handed to the sink
        capacity = max(int(capacity), 16)
        if sink is not None:
            capacity = min(capacity, self.chunk_rows)
        self._capacity = capacity
        self._buffers: dict[str, np.ndarray] = {
            name: np.zeros((self._capacity, *_ROW_FIELDS[name]), dtype=_DTYPES.get(name, float))
            for name in _RECORDED
        }
        self.events: list[ContactEvent] = []
        self._params: RobotParameters | None = None

    def __len__(self) -> int:
        """Rows recorded so far (those handed to the sink included)."""
        return self._flushed + self._size

    @property
    def capacity(self) -> int:
        """Rows the buffers hold before they grow (at most ``chunk_rows`` with a sink)."""
        return self._capacity

    @property
    def buffered(self) -> int:
        """Rows currently held in the buffers (not yet handed to a sink)."""
        return self._size

    def begin(self, params: RobotParameters) -> None:
        """The robot of the run (the derived COG rows of a chunk need it)."""
        self._params = params

    def reserve(self, rows: int) -> None:
        """Make room for ``rows`` more rows (the buffers double as often as needed)."""
        capacity = max(self._capacity, 16)  # 0 after finish() handed over empty buffers
        while self._size + rows > capacity:
            capacity *= 2
        if capacity == self._capacity:
            return
        for name, buffer in self._buffers.items():
            grown = np.zeros((capacity, *buffer.shape[1:]), dtype=buffer.dtype)
            grown[: self._size] = buffer[: self._size]
            self._buffers[name] = grown
        self._capacity = capacity

    def writable(self) -> tuple[dict[str, np.ndarray], int, int]:
        """Buffers with room up to the end of the current chunk, for a writer of rows.

        Returns:
            ``(buffers, start, limit)``: the raw buffers (keys as :data:`_RECORDED`), the
            buffer row the next row goes to, and the buffer row at which the chunk ends;
            the writer fills rows ``start .. limit - 1`` and reports with :meth:`commit`.
        """
        room = self.chunk_rows - len(self) % self.chunk_rows
        self.reserve(room)
        return self._buffers, self._size, self._size + room

    def commit(self, size: int) -> None:
        """A writer filled the buffer rows up to ``size``; a full chunk goes to the sink."""
        if not self._size <= size <= self._capacity:
            raise SimulationError(f"LogRecorder.commit: {size} rows outside the buffers")
        self._size = int(size)
        if self.sink is not None and self._size and len(self) % self.chunk_rows == 0:
            self._flush()

    def append(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        stance: bool,
        foot: np.ndarray,
        grf: np.ndarray,
        zmp: float | None,
        saturated: np.ndarray | None = None,
    ) -> None:
        """Add one row (``zmp`` None where undefined)."""
        if self._size == self._capacity:
            self.reserve(1)
        i = self._size
        b = self._buffers
        b["t"][i] = t
        b["q"][i] = q
        b["v"][i] = v
        b["tau"][i] = tau
        b["phase"][i] = stance
        b["foot"][i] = foot
        b["grf"][i] = grf
        if zmp is not None:
            b["zmp"][i] = zmp
            b["zmp_valid"][i] = True
        if saturated is not None:
            b["saturated"][i] = saturated
        self.commit(i + 1)

    def _rows(self, params: RobotParameters, copy: bool = True) -> dict[str, np.ndarray]:
        """The buffered rows with the derived COG rows (copies, or views with ``copy=False``)."""
        size = self._size
        rows = {name: buffer[:size].copy() if copy else buffer[:size]
                for name, buffer in self._buffers.items()}
        rows["zmp"][~rows["zmp_valid"]] = math.nan
        rows.update(derived_rows(params, rows["q"], rows["v"]))
        return rows

    def _flush(self) -> None:
        if self._params is None:
            raise SimulationError("LogRecorder: begin(params) must come before rows reach a sink")
        assert self.sink is not None
        self.sink(self._rows(self._params))
        self._flushed += self._size
        self._size = 0
        self._buffers["zmp_valid"][:] = False  # append() sets it only where the ZMP exists

    def finish(
        self,
        params: RobotParameters,
        failure: FailureReport | None = None,
        meta: dict[str, Any] | None = None,
    ) -> SimulationLog:
        """The rows so far as a :class:`SimulationLog`.

        The log holds the buffers themselves, shrunk to the rows (no copy; rows recorded
        later go to new buffers). With a sink, the remaining rows go to it and the log's rows
        are empty.
        """
        self._params = params
        if self.sink is not None:
            if self._size:
                self._flush()
            rows = self._rows(params)
        else:
            # the log takes the rows without a copy: each buffer shrinks to its rows in place
            # (numpy refuses while another reference or a view of it is alive: then a copy),
            # and the recorder, with no room left, puts a later row into new buffers
            for name in _RECORDED:
                try:
                    self._buffers[name].resize((self._size, *_ROW_FIELDS[name]), refcheck=True)
                except ValueError:
                    self._buffers[name] = self._buffers[name][: self._size].copy()
            self._capacity = self._size
            rows = self._rows(params, copy=False)
        return SimulationLog(
            **rows,
            events=tuple(self.events),
            failure=failure,
            meta=dict(meta or {}),
        )


def derived_rows(params: RobotParameters, q: np.ndarray, v: np.ndarray) -> dict[str, np.ndarray]:
    """The log's ``com``, ``vcom`` and ``mu_G`` of rows of ``q`` (N, 6) and ``v`` (N, 5).

    Eqs. (1)-(3) vectorised, operation for operation as :func:`~pinhop.model.analytic.
    cog_position`, :func:`~pinhop.model.analytic.cog_velocity` and
    :func:`~pinhop.model.analytic.angular_momentum` compute them from the paper's
    coordinates (:func:`pinhop.model.coordinates.q_to_paper`), so the rows are theirs bit for
    bit (a test holds them equal), with each absolute angle's sine and cosine computed once.
    """
    c, s = q[:, 2], q[:, 3]
    theta12, theta23 = q[:, 4], q[:, 5]
    theta3 = np.arctan2(s, c) + theta12 + theta23
    xdot_foot = c * v[:, 0] - s * v[:, 1]
    ydot_foot = s * v[:, 0] + c * v[:, 1]
    theta12dot, theta23dot = v[:, 3], v[:, 4]
    theta3dot = v[:, 2] + theta12dot + theta23dot
    theta2 = theta3 - theta23
    theta1 = theta2 - theta12
    w2 = theta3dot - theta23dot
    w1 = w2 - theta12dot
    a, b, c3 = params.cog_lever_a, params.cog_lever_b, params.cog_lever_c
    # the levers' projections: a cos(theta1), a sin(theta1), ...
    ca, sa = a * np.cos(theta1), a * np.sin(theta1)
    cb, sb = b * np.cos(theta2), b * np.sin(theta2)
    cc, sc = c3 * np.cos(theta3), c3 * np.sin(theta3)
    com, vcom = np.empty((q.shape[0], 2)), np.empty((q.shape[0], 2))
    com[:, 0] = q[:, 0] + (ca + cb + cc)
    com[:, 1] = q[:, 1] + (sa + sb + sc)
    vcom[:, 0] = xdot_foot - sa * w1 - sb * w2 - sc * theta3dot
    vcom[:, 1] = ydot_foot + ca * w1 + cb * w2 + cc * theta3dot
    mu_g = angular_momentum(params, theta12, theta23, theta12dot, theta23dot, theta3dot)
    return {"com": com, "vcom": vcom, "mu_G": np.asarray(mu_g, dtype=float).reshape(-1)}
