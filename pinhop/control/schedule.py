"""Commands over a stretch of time: a phase's reference table and the schedule a backend runs.

A :class:`CommandSchedule` is what a backend can run without calling back into Python.
"""

from __future__ import annotations

import math

import numpy as np

from pinhop.control.command import JointCommand, validated_zmp_window
from pinhop.control.observation import Observation
from pinhop.control.sinkage import SinkageCompensation
from pinhop.errors import ConfigurationError


class ReferenceTable:
    """Joint references of one phase, tabulated on a uniform grid from 0 to ``duration``.

    Between grid points the angles are cubic Hermite (from the angles and rates at both
    ends), the rates and feed-forward torques linear. Beyond ``duration`` the final angles
    and torques are held at zero rate; before 0 the first point applies.

    Args:
        duration: Length of the phase [s], >= 0.
        step: Grid step [s], > 0 (``duration / (n - 1)`` for n points).
        q_ref: Angles (theta1, theta12, theta23) [rad], shape (n, 3), n >= 2.
        v_ref: Their rates [rad/s], shape (n, 3).
        tau_ff: Feed-forward torques (ankle, knee, hip) [N m], shape (n, 3).
    """

    __slots__ = ("duration", "step", "rows", "_rows")

    def __init__(
        self,
        duration: float,
        step: float,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        tau_ff: np.ndarray,
    ) -> None:
        arrays = [np.asarray(a, dtype=float) for a in (q_ref, v_ref, tau_ff)]
        n = arrays[0].shape[0] if arrays[0].ndim == 2 else 0
        for name, array in zip(("q_ref", "v_ref", "tau_ff"), arrays, strict=True):
            if array.shape != (n, 3) or n < 2:
                raise ConfigurationError(
                    f"ReferenceTable.{name} must have shape (n, 3) with n >= 2, got {array.shape}"
                )
            if not np.isfinite(array).all():
                raise ConfigurationError(f"ReferenceTable.{name} must be finite")
        if not (math.isfinite(duration) and duration >= 0.0):
            raise ConfigurationError(f"ReferenceTable.duration must be >= 0 s, got {duration}")
        if not (math.isfinite(step) and step > 0.0):
            raise ConfigurationError(f"ReferenceTable.step must be > 0 s, got {step}")
        self.duration = float(duration)
        self.step = float(step)
        # one row per grid point: q_ref, step * v_ref (the Hermite tangents), v_ref, tau_ff
        rows = np.concatenate([arrays[0], self.step * arrays[1], arrays[1], arrays[2]], axis=1)
        rows.flags.writeable = False
        #: The table as an (n, 12) array, what a compiled backend reads.
        self.rows = rows
        # Python-float rows for :meth:`at`, called at every control step: plain float
        # arithmetic on 9 numbers beats a dozen numpy operations on (3,) arrays. Built at the
        # first call (a compiled backend reads ``rows`` and never calls ``at``).
        self._rows: list[list[float]] | None = None

    @property
    def q_ref(self) -> np.ndarray:
        """Angles at the grid points [rad], shape (n, 3) (read-only)."""
        return self.rows[:, 0:3]

    @property
    def v_ref(self) -> np.ndarray:
        """Rates at the grid points [rad/s], shape (n, 3) (read-only)."""
        return self.rows[:, 6:9]

    @property
    def tau_ff(self) -> np.ndarray:
        """Feed-forward torques at the grid points [N m], shape (n, 3) (read-only)."""
        return self.rows[:, 9:12]

    @classmethod
    def of_rows(cls, duration: float, step: float, rows: np.ndarray) -> ReferenceTable:
        """A table from its rows as :attr:`rows` lays them out (what a compiled builder writes).

        The caller vouches for the shape (n, 12), n >= 2, and for ``duration`` and ``step``;
        the rows are still checked to be finite. ``rows`` is taken over, not copied.
        """
        if not np.isfinite(rows).all():
            raise ConfigurationError("ReferenceTable rows must be finite")
        table = cls.__new__(cls)
        table.duration = float(duration)
        table.step = float(step)
        rows.flags.writeable = False
        table.rows = rows
        table._rows = None
        return table

    @classmethod
    def constant(cls, q_ref: np.ndarray) -> ReferenceTable:
        """A table that holds ``q_ref`` at zero rate and zero feed-forward torque."""
        q = np.asarray(q_ref, dtype=float).reshape(1, 3)
        zeros = np.zeros((2, 3))
        return cls(0.0, 1.0, np.repeat(q, 2, axis=0), zeros, zeros)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """References ``(q_ref, v_ref, tau_ff)`` at phase time ``t`` [s]."""
        rows = self._rows
        if rows is None:
            rows = self._rows = self.rows.tolist()
        n = len(rows)
        if t >= self.duration:
            last = rows[-1]
            out = np.array(last[0:3] + [0.0, 0.0, 0.0] + last[9:12])
            return out[0:3], out[3:6], out[6:9]
        s = max(t, 0.0) / self.step
        i = min(int(s), n - 2)
        w = s - i
        w2 = w * w
        w3 = w2 * w
        h00 = 2 * w3 - 3 * w2 + 1
        h10 = w3 - 2 * w2 + w
        h01 = -2 * w3 + 3 * w2
        h11 = w3 - w2
        u = 1 - w
        a, b = rows[i], rows[i + 1]
        out = np.array([
            h00 * a[0] + h10 * a[3] + h01 * b[0] + h11 * b[3],
            h00 * a[1] + h10 * a[4] + h01 * b[1] + h11 * b[4],
            h00 * a[2] + h10 * a[5] + h01 * b[2] + h11 * b[5],
            u * a[6] + w * b[6],
            u * a[7] + w * b[7],
            u * a[8] + w * b[8],
            u * a[9] + w * b[9],
            u * a[10] + w * b[10],
            u * a[11] + w * b[11],
        ])
        return out[0:3], out[3:6], out[6:9]



class CommandSchedule:
    """A controller's commands over a stretch of time, as a table a backend can run alone.

    For an observation at time ``t`` the command is: the references of :attr:`table` at
    phase time ``t - start``, shifted by :attr:`sinkage` when given, with the gains ``kp,
    kd`` and the ZMP window (the ankle torque bounds then follow from the observed normal
    force, see :meth:`command`). A :class:`ScheduledController` promises that its
    :meth:`~JointCommand` answers equal the schedule's up to the next touch-down or take-off
    and before the time :attr:`expires_at`. A backend that knows this
    (pinhop's compiled one) runs the schedule at every integrator step without calling back
    into Python, and asks for a new schedule at each contact event or expiry.

    Args:
        start: Time of phase time 0 [s].
        table: Tabulated references.
        kp: Proportional gains (ankle, knee, hip) [N m/rad], shape (3,).
        kd: Derivative gains [N m s/rad], shape (3,).
        zmp_window: Optional (lo, hi) ZMP window ahead of the ankle [m] (lo <= 0 <= hi).
        sinkage: Optional sinkage compensation.
        expires_at: Time [s] from which the schedule no longer applies (inf: until the next
            contact event). A backend ends an integrator step exactly there, so that the
            controller's switch (e.g. from the stance references to the next flight's) is not
            quantised to the step grid; the controller compares ``time >= expires_at`` with
            this very number.
    """

    __slots__ = ("start", "table", "kp", "kd", "zmp_window", "sinkage", "expires_at",
                 "_native")
    start: float
    table: ReferenceTable
    kp: np.ndarray
    kd: np.ndarray
    zmp_window: tuple[float, float] | None
    sinkage: SinkageCompensation | None
    expires_at: float
    _native: np.ndarray | None

    def __init__(
        self,
        start: float,
        table: ReferenceTable,
        kp: np.ndarray,
        kd: np.ndarray,
        zmp_window: tuple[float, float] | None = None,
        sinkage: SinkageCompensation | None = None,
        expires_at: float = math.inf,
    ) -> None:
        if not math.isfinite(start):
            raise ConfigurationError(f"CommandSchedule.start must be finite, got {start}")
        if math.isnan(expires_at):
            raise ConfigurationError("CommandSchedule.expires_at must not be NaN")
        gains = [np.asarray(g, dtype=float) for g in (kp, kd)]
        for name, gain in zip(("kp", "kd"), gains, strict=True):
            # three Python floats checked beat three numpy reductions (a schedule per phase)
            if gain.shape != (3,) or not all(
                math.isfinite(x) and x >= 0.0 for x in gain.tolist()
            ):
                raise ConfigurationError(
                    f"CommandSchedule.{name} must be 3 finite gains >= 0, got {gain}"
                )
            gain.flags.writeable = False
        zmp_window = validated_zmp_window("CommandSchedule", zmp_window)
        # immutable once built (a backend may cache what it derives from a schedule)
        for name, value in (
            ("start", float(start)), ("table", table), ("kp", gains[0]), ("kd", gains[1]),
            ("zmp_window", zmp_window), ("sinkage", sinkage),
            ("expires_at", float(expires_at)), ("_native", None),
        ):
            object.__setattr__(self, name, value)

    @classmethod
    def of_checked(
        cls,
        start: float,
        table: ReferenceTable,
        kp: np.ndarray,
        kd: np.ndarray,
        zmp_window: tuple[float, float] | None = None,
        sinkage: SinkageCompensation | None = None,
        expires_at: float = math.inf,
    ) -> CommandSchedule:
        """The schedule of parts its caller checked once (a controller's per-phase path).

        ``kp``, ``kd``: read-only float arrays of shape (3,), finite and >= 0;
        ``zmp_window``: as :func:`~pinhop.control.command.validated_zmp_window` returns it;
        ``start`` a finite float, ``expires_at`` a float, not NaN. What the constructor
        would build, without its checks.
        """
        schedule = object.__new__(cls)
        for name, value in (
            ("start", start), ("table", table), ("kp", kp), ("kd", kd),
            ("zmp_window", zmp_window), ("sinkage", sinkage), ("expires_at", expires_at),
            ("_native", None),
        ):
            object.__setattr__(schedule, name, value)
        return schedule

    def __setattr__(self, name: str, value: object) -> None:
        """Refuse: a schedule is immutable (build a new one instead)."""
        raise AttributeError(f"CommandSchedule is immutable: cannot set {name!r}")

    def expired(self, time: float) -> bool:
        """True when the schedule no longer applies at ``time`` [s]."""
        return time >= self.expires_at

    def command(self, observation: Observation) -> JointCommand:
        """The command for ``observation`` (see the class doc)."""
        q_ref, v_ref, tau_ff = self.table.at(observation.time - self.start)
        if self.sinkage is not None:
            q_ref, v_ref = self.sinkage.apply(observation.q, q_ref, v_ref)
        window = self.zmp_window
        bounds = None
        if window is not None:
            r_y = max(float(observation.contact.force[1]), 0.0)
            bounds = (window[0] * r_y, window[1] * r_y)
        return JointCommand.from_trusted(tau_ff, q_ref, v_ref, self.kp, self.kd, bounds, window)
