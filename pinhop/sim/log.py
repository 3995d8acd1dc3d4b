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
from pinhop.errors import ConfigurationError, SimulationError
from pinhop.model.analytic import angular_momentum, cog_position, cog_velocity
from pinhop.model.robot import RobotParameters

TOUCHDOWN = 0
TAKEOFF = 1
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
}
_DTYPES = {"phase": np.int8, "zmp_valid": np.bool_}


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
            missing = [k for k in (*_ROW_FIELDS, "event_time", "meta_json") if k not in archive]
            if missing:
                raise SimulationError(f"{path}: not a pinhop simulation log (missing {missing})")
            rows = {name: archive[name] for name in _ROW_FIELDS}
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


_RECORDED = ("t", "q", "v", "tau", "phase", "foot", "grf", "zmp", "zmp_valid")


class LogRecorder:
    """Growable row buffers for a run; :meth:`finish` makes the :class:`SimulationLog`.

    Only the state, torques and contact are recorded per step; the COG position and
    velocity and the angular momentum are computed once, vectorised, by :meth:`finish`
    (eqs. (1)-(3) of :mod:`pinhop.model.analytic`, which agree with Pinocchio's
    ``centerOfMass`` and ``computeCentroidalMomentum`` to 1e-15).

    With a ``sink`` the buffers hold at most ``chunk_rows`` rows: each full chunk (the
    schema's row keys, derived ``com``, ``vcom``, ``mu_G`` included) goes to the sink and is
    forgotten, so memory stays bounded however long the run; :meth:`finish` hands over the
    rest and returns a log with empty rows but complete events, failure and meta.

    Args:
        capacity: Initial number of rows (the buffers double when full).
        sink: Optional callable taking one ``dict[str, np.ndarray]`` of consecutive rows.
        chunk_rows: Rows per chunk handed to ``sink``.
        params: Robot parameters for the derived rows (set by the simulator when None).
    """

    def __init__(
        self,
        capacity: int = 4096,
        *,
        sink: Callable[[dict[str, np.ndarray]], object] | None = None,
        chunk_rows: int = 65536,
        params: RobotParameters | None = None,
    ) -> None:
        if sink is not None and not callable(sink):
            raise ConfigurationError(f"sink must be callable, got {type(sink).__name__}")
        if isinstance(capacity, bool) or not isinstance(capacity, int) or capacity < 0:
            raise ConfigurationError(f"capacity must be an integer >= 0, got {capacity!r}")
        if isinstance(chunk_rows, bool) or not isinstance(chunk_rows, int) or chunk_rows < 16:
            raise ConfigurationError(f"chunk_rows must be an integer >= 16, got {chunk_rows!r}")
        self.sink = sink
        self.chunk_rows = chunk_rows
        self.params = params
        self.rows_flushed = 0
        self._size = 0
        self._capacity = chunk_rows if sink is not None else max(int(capacity), 16)
        self._buffers: dict[str, np.ndarray] = {
            name: np.zeros((self._capacity, *_ROW_FIELDS[name]), dtype=_DTYPES.get(name, float))
            for name in _RECORDED
        }
        self.events: list[ContactEvent] = []

    def __len__(self) -> int:
        return self._size

    def reserve(self, rows: int) -> None:
        """Make room for ``rows`` more rows (doubling, or with a sink: flushing a chunk)."""
        if self.sink is not None and self._size + rows > self._capacity and self._size:
            self.flush()
        capacity = self._capacity
        while self._size + rows > capacity:
            capacity *= 2
        if capacity == self._capacity:
            return
        for name, buffer in self._buffers.items():
            grown = np.zeros((capacity, *buffer.shape[1:]), dtype=buffer.dtype)
            grown[: self._size] = buffer[: self._size]
            self._buffers[name] = grown
        self._capacity = capacity

    def flush(self) -> None:
        """Hand the buffered rows to the sink (with the derived rows) and empty the buffers."""
        if self.sink is None or self._size == 0:
            return
        if self.params is None:
            raise ConfigurationError("a LogRecorder with a sink needs params before a flush")
        self.sink(self._rows(self.params))
        self.rows_flushed += self._size
        self._size = 0
        for name in ("zmp", "zmp_valid"):  # append() sets these only where defined
            self._buffers[name][:] = 0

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
        self._size += 1

    def _rows(self, params: RobotParameters) -> dict[str, np.ndarray]:
        """Copies of the buffered rows, with the derived ``com``, ``vcom`` and ``mu_G``."""
        rows = {name: buffer[: self._size].copy() for name, buffer in self._buffers.items()}
        rows["zmp"][~rows["zmp_valid"]] = math.nan
        q, v = rows["q"], rows["v"]
        paper = _paper_coordinates(q, v)
        x_foot, y_foot, th12, th23, th3, xd, yd, th12d, th23d, th3d = paper
        com = np.stack(cog_position(params, x_foot, y_foot, th12, th23, th3), axis=-1)
        vcom = np.stack(
            cog_velocity(params, th12, th23, th3, xd, yd, th12d, th23d, th3d), axis=-1
        )
        mu_g = np.asarray(angular_momentum(params, th12, th23, th12d, th23d, th3d), dtype=float)
        rows["com"] = com.reshape(-1, 2)
        rows["vcom"] = vcom.reshape(-1, 2)
        rows["mu_G"] = mu_g.reshape(-1)
        return rows

    def finish(
        self,
        params: RobotParameters,
        failure: FailureReport | None = None,
        meta: dict[str, Any] | None = None,
    ) -> SimulationLog:
        """The rows so far as a :class:`SimulationLog` (copies of the buffers).

        With a sink, the remaining rows go to the sink and the log's rows are empty.
        """
        if self.sink is not None:
            self.params = self.params or params
            self.flush()
        rows = self._rows(params)
        return SimulationLog(
            **rows,
            events=tuple(self.events),
            failure=failure,
            meta=dict(meta or {}),
        )


def _paper_coordinates(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
    """Vectorised :func:`pinhop.model.coordinates.q_to_paper` and ``v_to_paper``."""
    c, s = q[:, 2], q[:, 3]
    theta1 = np.arctan2(s, c)
    theta3 = theta1 + q[:, 4] + q[:, 5]
    xdot = c * v[:, 0] - s * v[:, 1]
    ydot = s * v[:, 0] + c * v[:, 1]
    theta3dot = v[:, 2] + v[:, 3] + v[:, 4]
    return (q[:, 0], q[:, 1], q[:, 4], q[:, 5], theta3, xdot, ydot, v[:, 3], v[:, 4], theta3dot)
