"""The feasibility table on disk: one Parquet file (pyarrow), one row per candidate hop.

Schema (every float in SI units and radians; angles are never in degrees in the file):

* ``index`` (int64): the candidate's position in its sweep (grid order or sample number).
* inputs (float64): :data:`~pinhop.feasibility.evaluation.INPUT_COLUMNS` -- ``velocity``,
  ``step_length``, ``step_height`` (nu, lambda, delta), ``takeoff_theta12/23/3``,
  ``touchdown_theta12/23/3``, ``foot_xdot``, ``foot_ydot``, ``foot_xddot``, ``foot_yddot``
  (touch-down foot motion), ``clearance_height``, ``clearance_time`` (t*/T_fl) and
  ``previous_velocity/step_length/step_height`` (NaN: steady state).
* ``feasible`` (bool); ``status`` (string: feasible, infeasible, planning_failed);
  ``binding`` (string: a constraint name, "planning" or "flight_time"), ``binding_phase``
  (stance, flight, impact), ``binding_time`` (hop time [s]: -T_st..0 stance, 0..T_fl flight),
  ``binding_margin``; ``min_margin`` (the smallest normalised margin, -inf for a planning
  failure); ``cause`` (the planner's message for a planning failure, else empty).
* ``margin_<constraint>`` (float64) for each constraint of
  :mod:`pinhop.feasibility.constraints` (normalised, >= 0 satisfied; NaN not evaluated).
* key figures (float64): :data:`~pinhop.feasibility.evaluation.FIGURE_COLUMNS`.

The file's schema metadata key ``pinhop`` holds JSON: ``pinhop_version``,
``schema_version``, ``sweep`` (the sweep's settings as run), ``limits`` (the limits checked
against), ``constraints``. Open it with ``pandas.read_parquet(path)`` or
:func:`read_table`.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pinhop.atomic import atomic_path
from pinhop.errors import ConfigurationError
from pinhop.feasibility.constraints import CONSTRAINTS
from pinhop.feasibility.evaluation import FIGURE_COLUMNS, INPUT_COLUMNS

SCHEMA_VERSION = 1
METADATA_KEY = b"pinhop"
STRING_COLUMNS = ("status", "binding", "binding_phase", "cause")
#: Every column in file order.
COLUMNS: tuple[str, ...] = (
    "index",
    *INPUT_COLUMNS,
    "feasible",
    *STRING_COLUMNS[:3],
    "binding_time",
    "binding_margin",
    "min_margin",
    "cause",
    *(f"margin_{c}" for c in CONSTRAINTS),
    *FIGURE_COLUMNS,
)


def _pyarrow() -> Any:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ModuleNotFoundError:
        raise ConfigurationError(
            "feasibility tables need pyarrow: pip install 'pinhop[table]'"
        ) from None
    return pa, pq


def schema() -> Any:
    """The pyarrow schema of a feasibility table (without metadata)."""
    pa, _ = _pyarrow()
    fields = []
    for name in COLUMNS:
        if name == "index":
            kind = pa.int64()
        elif name == "feasible":
            kind = pa.bool_()
        elif name in STRING_COLUMNS:
            kind = pa.string()
        else:
            kind = pa.float64()
        fields.append(pa.field(name, kind, nullable=False))
    return pa.schema(fields)


def to_arrow(columns: dict[str, np.ndarray], metadata: dict | None = None) -> Any:
    """A pyarrow Table of evaluation columns (plus ``index``), in the schema's order."""
    pa, _ = _pyarrow()
    missing = [name for name in COLUMNS if name not in columns]
    if missing:
        raise ConfigurationError(f"table columns missing: {', '.join(missing)}")
    arrays = []
    base = schema()
    for f in base:
        values = np.asarray(columns[f.name])
        if f.name in STRING_COLUMNS:
            arrays.append(pa.array(values.astype(str), type=pa.string()))
        else:
            arrays.append(pa.array(values, type=f.type))
    meta = None if metadata is None else {METADATA_KEY: json.dumps(metadata).encode()}
    return pa.Table.from_arrays(arrays, schema=base.with_metadata(meta))


def write_parquet(path: str | os.PathLike[str], table: Any) -> Path:
    """Write a pyarrow Table atomically (a reader never sees a half-written file)."""
    _, pq = _pyarrow()
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")
    return Path(path)


def read_arrow(path: str | os.PathLike[str]) -> Any:
    """The pyarrow Table stored at ``path``, checked against the schema."""
    _, pq = _pyarrow()
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError(f"feasibility table {path}: no such file")
    try:
        table = pq.read_table(path)
    except Exception as exc:  # pyarrow raises its own ArrowInvalid, OSError ...
        raise ConfigurationError(f"feasibility table {path}: cannot read it ({exc})") from None
    missing = [name for name in COLUMNS if name not in table.column_names]
    if missing:
        raise ConfigurationError(
            f"feasibility table {path}: not a pinhop table (missing {', '.join(missing[:4])})"
        )
    return table


@dataclass(frozen=True)
class FeasibilityTable:
    """A feasibility table in memory: numpy columns and the file's metadata.

    Attributes:
        columns: Column name -> numpy array (strings as ``str`` arrays).
        metadata: The ``pinhop`` metadata (sweep settings, version, limits).
        path: Where it was read from (None if built in memory).
    """

    columns: dict[str, np.ndarray]
    metadata: dict
    path: Path | None = None

    def __len__(self) -> int:
        return int(self.columns["index"].size)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise ConfigurationError(
                f"the feasibility table has no column {name!r}; columns: {', '.join(COLUMNS)}"
            ) from None

    def row(self, i: int) -> dict[str, Any]:
        """Row ``i`` as a dict."""
        return {k: v[i] for k, v in self.columns.items()}

    @classmethod
    def read(cls, path: str | os.PathLike[str]) -> FeasibilityTable:
        """Read a table written by :func:`pinhop.feasibility.sweep.run_sweep`."""
        table = read_arrow(path)
        meta = table.schema.metadata or {}
        metadata = json.loads(meta[METADATA_KEY]) if METADATA_KEY in meta else {}
        columns = {}
        for name in table.column_names:
            col = table.column(name)
            if name in STRING_COLUMNS:
                columns[name] = np.array(col.to_pylist(), dtype=str)
            else:
                columns[name] = col.to_numpy()
        return cls(columns, metadata, Path(path))


def read_table(path: str | os.PathLike[str]) -> FeasibilityTable:
    """Read a feasibility table (see :class:`FeasibilityTable`)."""
    return FeasibilityTable.read(path)
