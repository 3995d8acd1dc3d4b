"""Long runs in bounded memory: the log streamed to disk, the hops measured on the fly.

A :class:`~pinhop.sim.log.LogRecorder` with a ``sink`` hands the simulator's rows over in
chunks (``dict[str, np.ndarray]`` of consecutive rows). Two consumers here:

* :class:`StreamingNpzWriter` spills each key's rows to a temporary file next to the
  destination and, at :meth:`~StreamingNpzWriter.close`, streams every spill into one member
  of the final ``log.npz`` (a zip64 archive with ``np.lib.format`` headers), so the file is
  exactly what :func:`numpy.savez_compressed` would write and every ``log.npz`` reader
  (:meth:`pinhop.sim.log.SimulationLog.load`, the figures) keeps working, while memory holds
  one block at a time.
* :class:`HopMeter` measures each hop (:class:`~pinhop.experiments.paper.HopMetrics`) from
  the rows around its touch-down and keeps only the rows since the last take-off: time
  linear in the run's length, memory of one hop.

Every temporary file is named with :data:`pinhop.atomic.TMP_PREFIX` so that an interrupted
or killed run's leftovers are recognised (and removed by the next run into the folder).
"""

from __future__ import annotations

import math
import os
import weakref
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pinhop.atomic import atomic_path, temporary_name
from pinhop.errors import ConfigurationError
from pinhop.sim.log import TAKEOFF, TOUCHDOWN, ContactEvent
from pinhop.validation import check_types

#: Rows per block when the spills are copied into the archive.
BLOCK_ROWS = 65536

#: Columns the hop measurement needs (theta3 is added from ``q``).
_METER_KEYS = ("t", "phase", "foot", "grf", "zmp", "zmp_valid", "vcom", "mu_G")


class StreamingNpzWriter:
    """Write an npz log of any length with bounded memory (see the module docstring).

    Use it as the ``sink`` of a :class:`~pinhop.sim.log.LogRecorder`; then :meth:`close`
    (writes the archive atomically and removes the spills) or :meth:`abort` (removes
    everything). Chunks must carry the same keys, dtypes and trailing shapes every time.

    Args:
        path: The ``.npz`` file to write.
        compress: Deflate the members (as ``savez_compressed``, level 1: about as small
            and several times faster); False stores them.
    """

    def __init__(self, path: str | os.PathLike[str], compress: bool = True) -> None:
        check_types("StreamingNpzWriter", path=(path, (str, os.PathLike)))
        self.path = Path(path)
        if self.path.name == "":
            raise ConfigurationError(f"log path {path!r} has no file name")
        self.compress = bool(compress)
        self.rows = 0
        self._spills: dict[str, tuple[Path, Any]] = {}
        self._layout: dict[str, tuple[np.dtype, tuple[int, ...]]] = {}
        self._closed = False
        self._written: Path | None = None
        # a writer dropped without close() or abort() (or left at exit) removes its spills
        weakref.finalize(self, _remove_spills, self._spills)

    def __call__(self, chunk: Mapping[str, np.ndarray]) -> None:
        """Append one chunk of rows (the sink interface)."""
        self.write(chunk)

    def write(self, chunk: Mapping[str, np.ndarray]) -> None:
        """Append one chunk of consecutive rows under the same keys as every other chunk."""
        if self._closed:
            raise ConfigurationError("the log writer is closed")
        lengths = {int(np.shape(a)[0]) for a in chunk.values()}
        if len(lengths) != 1:
            raise ConfigurationError(f"a log chunk has arrays of different lengths {lengths}")
        if self._layout and set(chunk) != set(self._layout):
            raise ConfigurationError(
                f"a log chunk has keys {sorted(chunk)}, expected {sorted(self._layout)}"
            )
        for key, value in chunk.items():
            array = np.ascontiguousarray(value)
            layout = (array.dtype, array.shape[1:])
            if key not in self._layout:
                self._layout[key] = layout
                spill = self.path.parent / temporary_name(f"{self.path.stem}.{key}.bin")
                self._spills[key] = (spill, open(spill, "wb"))  # noqa: SIM115 - closed in close
            elif self._layout[key] != layout:
                raise ConfigurationError(
                    f"log chunk key {key!r} changed from {self._layout[key]} to {layout}"
                )
            array.tofile(self._spills[key][1])
        self.rows += lengths.pop()

    def close(self, arrays: Mapping[str, Any] | None = None) -> Path:
        """Write the archive (the rows, then ``arrays``) and clean up.

        Args:
            arrays: Further (small) arrays to store, e.g. the events and meta.

        Returns:
            The path written (a second call writes nothing and returns it again).
        """
        if self._written is not None:
            return self._written
        if self._closed:
            raise ConfigurationError(f"the log writer of {self.path} was aborted")
        try:
            for _, stream in self._spills.values():
                stream.close()
            with atomic_path(self.path) as tmp:
                self._write_archive(tmp, dict(arrays or {}))
            self._written = self.path
        finally:
            self.abort()
        return self.path

    def abort(self) -> None:
        """Remove the spills (the destination is left as it was)."""
        self._closed = True
        _remove_spills(self._spills)

    def _write_archive(self, tmp: Path, arrays: dict[str, Any]) -> None:
        method = zipfile.ZIP_DEFLATED if self.compress else zipfile.ZIP_STORED
        with zipfile.ZipFile(tmp, "w", compression=method, compresslevel=1,
                             allowZip64=True) as archive:
            for key, (dtype, shape) in self._layout.items():
                self._copy_spill(archive, key, dtype, shape)
            for key, value in arrays.items():
                with archive.open(f"{key}.npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)

    def _member_header(self, member: Any, dtype: np.dtype, shape: tuple[int, ...]) -> None:
        header = {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False,
                  "shape": (self.rows, *shape)}
        np.lib.format.write_array_header_2_0(member, header)

    def _copy_spill(self, archive: zipfile.ZipFile, key: str, dtype: np.dtype,
                    shape: tuple[int, ...]) -> None:
        spill = self._spills[key][0]
        row_bytes = dtype.itemsize * int(np.prod(shape, dtype=int))
        with archive.open(f"{key}.npy", "w", force_zip64=True) as member, \
                open(spill, "rb") as source:
            self._member_header(member, dtype, shape)
            while block := source.read(BLOCK_ROWS * max(row_bytes, 1)):
                member.write(block)

def _remove_spills(spills: dict[str, tuple[Path, Any]]) -> None:
    for spill, stream in spills.values():
        try:
            stream.close()
        finally:
            spill.unlink(missing_ok=True)
    spills.clear()


#: Columns of :attr:`HopMeter.stats`, one row per touch-down event:
#: the last take-off before it (or the log's start) [s], its time [s], the number of flight
#: rows between, their mean forward COG velocity [m/s], highest foot height [m] and mean
#: angular momentum [kg m^2/s], theta3 at the first row at or after the touch-down [rad];
#: over the loaded stance rows up to the next take-off: the smallest and largest ZMP [m]
#: and, after the impact window, the largest |R_x| / R_y [-].
STAT_COLUMNS = (
    "takeoff_time", "touchdown_time", "flight_rows", "flight_velocity", "foot_apex", "mu_G",
    "theta3_touchdown", "zmp_min", "zmp_max", "friction_ratio",
)
S = {name: i for i, name in enumerate(STAT_COLUMNS)}


class HopMeter:
    """Measure hops from a stream of log chunks, keeping only the rows of the current hop.

    Feed every chunk in order (:meth:`__call__`, usable as or inside a recorder's sink) with
    ``events`` the run's growing event list; :meth:`finish` closes the last hop. The
    statistics per touch-down are exactly those :func:`~pinhop.experiments.paper.measure_hops`
    takes: a flight from the last take-off to the touch-down, a stance from the touch-down
    to the next take-off (or the log's end).

    Args:
        events: The run's contact events (a list the simulator appends to), in time order.
        weight: M g [N], for the loaded-row threshold.
        loaded_fraction: Fraction of the weight above which stance rows count.
        impact_window: Time after a touch-down left out of the friction ratio [s].
    """

    def __init__(
        self,
        events: Sequence[ContactEvent],
        weight: float,
        loaded_fraction: float,
        impact_window: float,
    ) -> None:
        check_types("HopMeter", weight=(weight, float), loaded_fraction=(loaded_fraction, float),
                    impact_window=(impact_window, float))
        self.events = events
        self.weight = float(weight)
        self.loaded_fraction = float(loaded_fraction)
        self.impact_window = float(impact_window)
        self._stats = np.empty((64, len(STAT_COLUMNS)))
        self.measured = 0  # touch-downs measured (rows of the stats table)
        self.first_foot: np.ndarray | None = None
        self.start_time = math.nan
        self.rows = 0
        self._pending: dict[str, np.ndarray] | None = None
        self._seen = 0
        self._touchdowns: list[float] = []  # not yet measured
        self._takeoffs: list[float] = []  # the ones a touch-down still to measure may need
        self._last_takeoff = math.nan  # the latest take-off dropped from that list

    @property
    def stats(self) -> np.ndarray:
        """The statistics of the touch-downs measured so far, (n, len(STAT_COLUMNS))."""
        return self._stats[: self.measured]

    def __call__(self, chunk: Mapping[str, np.ndarray]) -> None:
        """Take one chunk of consecutive rows (needs ``q`` or ``theta3`` and the meter keys)."""
        n = int(np.shape(chunk["t"])[0])
        if n == 0:
            return
        part = {key: np.asarray(chunk[key]) for key in _METER_KEYS}
        part["theta3"] = (
            np.asarray(chunk["theta3"]) if "theta3" in chunk else body_angles(chunk["q"])
        )
        if self.first_foot is None:
            self.first_foot = np.array(part["foot"][0], dtype=float)
            self.start_time = float(part["t"][0])
        if self._pending is None:
            self._pending = part
        else:
            self._pending = {k: np.concatenate([self._pending[k], part[k]]) for k in part}
        self.rows += n
        self._measure(final=False)

    def finish(self) -> np.ndarray:
        """Close the hops still open at the log's end; returns every touch-down's stats."""
        self._measure(final=True)
        return self.stats

    def _scan_events(self) -> None:
        events = self.events
        while self._seen < len(events):
            event = events[self._seen]
            (self._touchdowns if event.kind == TOUCHDOWN else self._takeoffs).append(event.time)
            self._seen += 1

    def _measure(self, final: bool) -> None:
        self._scan_events()
        rows = self._pending
        if rows is None:
            return
        t = rows["t"]
        keep = 0
        done = 0
        for t_down in self._touchdowns:
            takeoffs = self._takeoffs
            earlier = [x for x in takeoffs if x < t_down]
            t_up = earlier[-1] if earlier else self._last_takeoff
            if math.isnan(t_up):
                t_up = self.start_time
            later = [x for x in takeoffs if x > t_down]
            if later:
                t_next = later[0]
                if not final and t[-1] < t_next:
                    break  # the stance's rows have not all arrived
            elif final:
                t_next = float(t[-1])
            else:
                break
            self._append(self._stats_row(rows, t_up, t_down, t_next))
            done += 1
            keep = max(keep, int(np.searchsorted(t, t_next, side="left")))
            # later touch-downs need only take-offs from this one's next on
            dropped = [x for x in takeoffs if x < t_next]
            if dropped:
                self._last_takeoff = dropped[-1]
            self._takeoffs = [x for x in takeoffs if x >= t_next]
        del self._touchdowns[:done]
        if keep:  # drop the rows no later hop needs (a copy, so their memory is released)
            rows = {k: v[keep:].copy() for k, v in rows.items()}
        self._pending = rows

    def _append(self, row: list[float]) -> None:
        if self.measured == len(self._stats):
            grown = np.empty((2 * len(self._stats), len(STAT_COLUMNS)))
            grown[: self.measured] = self._stats
            self._stats = grown
        self._stats[self.measured] = row
        self.measured += 1

    def _stats_row(self, rows: dict[str, np.ndarray], t_up: float, t_down: float,
                   t_next: float) -> list[float]:
        t, phase = rows["t"], rows["phase"]
        a = int(np.searchsorted(t, t_up, side="left"))
        b = int(np.searchsorted(t, t_down, side="right"))
        c = int(np.searchsorted(t, t_down, side="left"))
        d = int(np.searchsorted(t, t_next, side="right"))
        flight = phase[a:b] == 0
        count = int(np.count_nonzero(flight))
        if count:
            velocity = float(np.mean(rows["vcom"][a:b, 0][flight]))
            apex = float(np.max(rows["foot"][a:b, 1][flight]))
            mu = float(np.mean(rows["mu_G"][a:b][flight]))
        else:
            velocity = apex = mu = math.nan
        td_row = min(c, len(t) - 1)
        theta3 = float(rows["theta3"][td_row]) if len(t) else math.nan
        grf = rows["grf"][c:d]
        loaded = (phase[c:d] == 1) & (grf[:, 1] > self.loaded_fraction * self.weight)
        zmp_rows = loaded & rows["zmp_valid"][c:d].astype(bool)
        if zmp_rows.any():
            zmp = rows["zmp"][c:d][zmp_rows]
            zmp_min, zmp_max = float(np.min(zmp)), float(np.max(zmp))
        else:
            zmp_min = zmp_max = math.nan
        settled = loaded & (t[c:d] >= t_down + self.impact_window)
        ratio = (
            float(np.max(np.abs(grf[settled, 0]) / grf[settled, 1]))
            if settled.any() else math.nan
        )
        return [t_up, t_down, count, velocity, apex, mu, theta3, zmp_min, zmp_max, ratio]


def body_angles(q: np.ndarray) -> np.ndarray:
    """Body angle theta3 = theta1 + theta12 + theta23 [rad] for each row of an (N, 6) ``q``."""
    q = np.asarray(q, dtype=float)
    return np.arctan2(q[:, 3], q[:, 2]) + q[:, 4] + q[:, 5]


__all__ = [
    "BLOCK_ROWS",
    "HopMeter",
    "STAT_COLUMNS",
    "StreamingNpzWriter",
    "body_angles",
    "TAKEOFF",
]
