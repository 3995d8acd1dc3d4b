"""Course files: the :class:`Course`, its TOML form and the built-in course files.

Part of :mod:`pinhop.experiments.course` (the file format is in its module docstring).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pinhop.errors import ConfigurationError
from pinhop.sim.surfaces import GAP_DEPTH, Surface, SurfaceTerrain

#: Folder of the built-in course files.
COURSES_DIR = Path(__file__).resolve().parent.parent / "data" / "courses"

@dataclass(frozen=True)
class Course:
    """A terrain to cross.

    Attributes:
        name: Short name.
        terrain: The surfaces and gaps.
        goal_x: Cross to this abscissa [m].
        velocity: Nominal forward speed [m/s].
        start_x: Ankle at the first take-off [m] (None: chosen on the first surface).
        footholds: Explicit foothold abscissae, the start first [m] (None: chosen).
    """

    name: str
    terrain: SurfaceTerrain
    goal_x: float
    velocity: float = 1.0
    start_x: float | None = None
    footholds: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        """Reject bad numbers."""
        for attr in ("goal_x", "velocity"):
            value = getattr(self, attr)
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise ConfigurationError(f"course '{self.name}': {attr} must be a finite number")
        if self.velocity <= 0:
            raise ConfigurationError(f"course '{self.name}': velocity must be > 0 m/s")

    def to_toml(self) -> str:
        """The course as a TOML file's text (what :func:`load_course` reads)."""
        lines = [f'name = "{self.name}"', f"goal_x = {self.goal_x!r}",
                 f"velocity = {self.velocity!r}"]
        if self.start_x is not None:
            lines.append(f"start_x = {self.start_x!r}")
        if self.footholds is not None:
            lines.append("footholds = [" + ", ".join(repr(x) for x in self.footholds) + "]")
        if self.terrain.gap_depth != GAP_DEPTH:
            lines.append(f"gap_depth = {self.terrain.gap_depth!r}")
        for s in self.terrain.surfaces:
            lines += ["", "[[surface]]"]
            if s.name:
                lines.append(f'name = "{s.name}"')
            lines += [f"from = {s.x0!r}", f"to = {s.x1!r}"]
            if s.y0 == s.y1:
                lines.append(f"height = {s.y0!r}")
            else:
                lines.append(f"height = [{s.y0!r}, {s.y1!r}]")
        return "\n".join(lines) + "\n"


def _number(source: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigurationError(f"{source}: {key} must be a finite number, got {value!r}")
    return float(value)


_TOP_KEYS = {"name", "goal_x", "velocity", "start_x", "footholds", "gap_depth", "surface"}
_SURFACE_KEYS = {"from", "to", "height", "name"}


def parse_course(data: dict[str, Any], source: str = "course") -> Course:
    """A :class:`Course` from the parsed TOML table ``data`` (errors name ``source``)."""
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ConfigurationError(f"{source}: unknown key(s) {', '.join(unknown)}")
    for key in ("goal_x", "surface"):
        if key not in data:
            raise ConfigurationError(f"{source}: missing '{key}'")
    surfaces = []
    if not isinstance(data["surface"], list):
        raise ConfigurationError(f"{source}: 'surface' must be an array of tables [[surface]]")
    for k, item in enumerate(data["surface"]):
        where = f"{source}: surface {k}"
        if not isinstance(item, dict):
            raise ConfigurationError(f"{where} must be a table")
        bad = sorted(set(item) - _SURFACE_KEYS)
        if bad:
            raise ConfigurationError(f"{where}: unknown key(s) {', '.join(bad)}")
        for key in ("from", "to", "height"):
            if key not in item:
                raise ConfigurationError(f"{where}: missing '{key}'")
        height = item["height"]
        if isinstance(height, list):
            if len(height) != 2:
                raise ConfigurationError(f"{where}: height must be a number or [start, end]")
            y0, y1 = (_number(where, "height", h) for h in height)
        else:
            y0 = y1 = _number(where, "height", height)
        surfaces.append(Surface(
            _number(where, "from", item["from"]), _number(where, "to", item["to"]), y0, y1,
            str(item.get("name", "")),
        ))
    terrain = SurfaceTerrain(
        surfaces, _number(source, "gap_depth", data.get("gap_depth", GAP_DEPTH))
    )
    footholds = data.get("footholds")
    if footholds is not None:
        if not isinstance(footholds, list):
            raise ConfigurationError(f"{source}: footholds must be an array of x [m]")
        footholds = tuple(_number(source, "footholds", x) for x in footholds)
    start = data.get("start_x")
    return Course(
        name=str(data.get("name", Path(source).stem)),
        terrain=terrain,
        goal_x=_number(source, "goal_x", data["goal_x"]),
        velocity=_number(source, "velocity", data.get("velocity", 1.0)),
        start_x=None if start is None else _number(source, "start_x", start),
        footholds=footholds,
    )


def load_course(path: str | Path) -> Course:
    """Read a course file (a built-in name such as ``"stairs_up"`` works too)."""
    p = Path(path)
    if not p.exists() and (COURSES_DIR / f"{path}.toml").exists():
        p = COURSES_DIR / f"{path}.toml"
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigurationError(f"course file {path}: cannot read it: {exc}") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"course file {path}: not valid TOML: {exc}") from exc
    return parse_course(data, str(path))


def builtin_courses() -> dict[str, Path]:
    """The built-in course files by name."""
    return {p.stem: p for p in sorted(COURSES_DIR.glob("*.toml"))}
