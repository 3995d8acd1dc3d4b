"""Input checks shared by the API and the command line: one clear line per bad input.

* :func:`check_fields` -- the one call a dataclass's ``__post_init__`` makes: every field
  annotated ``float``/``int`` (optionally ``| None``) must be a real, finite number (not a
  bool, not a string), and every field annotated with a class must be an instance of it;
  otherwise :class:`~pinhop.errors.ConfigurationError` names the class, field and value.
* :func:`finite` -- one number, with optional bounds.
* :func:`cli_number` -- an ``argparse`` ``type=`` that checks a range at parse time.
* :func:`read_text` -- a text file (TOML, URDF) as UTF-8, with a one-line error.
* :func:`check_urdf` -- what pinhop's model layer supports, checked on the XML before
  urdfdom sees (and prints about) the file.
"""

from __future__ import annotations

import argparse
import functools
import math
import types
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

from pinhop.atomic import temporary_name
from pinhop.errors import ConfigurationError, ModelError

_NUMBER_TYPES = (float, int)


def finite(
    name: str,
    value: object,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    integer: bool = False,
) -> float:
    """``value`` as a float if it is a real finite number within the bounds, else raise.

    Args:
        name: What the value is (for the message).
        value: The value.
        low: Smallest allowed value (None: no bound).
        high: Largest allowed value (None: no bound).
        low_open: Exclude ``low`` itself.
        integer: Require a whole number.

    Raises:
        ConfigurationError: Not a number, a bool, NaN/inf, fractional or out of range.
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        try:
            import numpy as np

            if isinstance(value, np.generic) and np.issubdtype(type(value), np.number):
                value = value.item()
            else:
                raise TypeError
        except TypeError:
            raise ConfigurationError(
                f"{name} must be a number, got {type(value).__name__} {value!r}"
            ) from None
    number = float(value)  # type: ignore[arg-type]
    if not math.isfinite(number):
        raise ConfigurationError(f"{name} must be a finite number, got {value!r}")
    if integer and number != int(number):
        raise ConfigurationError(f"{name} must be a whole number, got {value!r}")
    if low is not None and (number < low or (low_open and number == low)):
        relation = ">" if low_open else ">="
        raise ConfigurationError(f"{name} must be {relation} {low:g}, got {value!r}")
    if high is not None and number > high:
        raise ConfigurationError(f"{name} must be <= {high:g}, got {value!r}")
    return number


@functools.cache
def _field_kinds(cls: type) -> tuple[tuple[str, str, Any, bool], ...]:
    """(name, kind, types, optional) per checked field of a dataclass.

    kind "number": ``float``/``int`` annotations; "instance": classes (or unions of them)
    other than ``bool``; anything else (generics, literals, protocols) is not checked here.
    """
    import dataclasses

    try:
        hints = typing.get_type_hints(cls)
    except Exception:  # noqa: BLE001 - unresolvable annotations: check nothing
        return ()
    out = []
    for f in dataclasses.fields(cls):
        hint = hints.get(f.name)
        optional = False
        args: tuple[Any, ...] = (hint,)
        if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
            args = tuple(a for a in typing.get_args(hint) if a is not type(None))
            optional = len(args) != len(typing.get_args(hint))
        if not args:
            continue
        if all(a in _NUMBER_TYPES for a in args):
            out.append((f.name, "number", float, optional))
        elif all(isinstance(a, type) and a is not bool and not _is_protocol(a) for a in args):
            out.append((f.name, "instance", args, optional))
    return tuple(out)


def _is_protocol(cls: type) -> bool:
    return bool(getattr(cls, "_is_protocol", False))


def check_fields(obj: object) -> None:
    """Raise :class:`ConfigurationError` for a field of the wrong type or a non-finite number.

    For dataclasses: fields annotated ``float``, ``int``, ``float | int`` (optionally
    ``| None``) must hold real finite numbers (not bools); fields annotated with classes
    (``HopObjective``, ``str``, ``FootMotion | KickFactors | None``, ...) must hold an
    instance of one. Other fields are left to the class's own checks.
    """
    cls = type(obj)
    for name, kind, expected, optional in _field_kinds(cls):
        value = getattr(obj, name)
        if value is None and optional:
            continue
        label = f"{cls.__name__}.{name}"
        if kind == "number":
            finite(label, value)
        elif not isinstance(value, expected):
            names = " or ".join(t.__name__ for t in expected) + (" or None" if optional else "")
            raise ConfigurationError(
                f"{label} must be a {names}, got {type(value).__name__} {value!r}"
            )


def check_types(owner: str, **values: tuple[object, type | tuple[type, ...]]) -> None:
    """Raise :class:`ConfigurationError` unless each ``name=(value, types)`` matches.

    ``float`` in ``types`` means a real finite number (not a bool).
    """
    for name, (value, expected) in values.items():
        kinds = expected if isinstance(expected, tuple) else (expected,)
        if value is None and type(None) in kinds:
            continue
        if float in kinds:
            finite(f"{owner} {name}", value)
        elif not isinstance(value, kinds):
            names = " or ".join("None" if t is type(None) else t.__name__ for t in kinds)
            raise ConfigurationError(
                f"{owner} {name} must be a {names}, got {type(value).__name__}"
            )


def cli_number(
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    integer: bool = False,
) -> Callable[[str], float | int]:
    """An ``argparse`` ``type=`` for a number in ``[low, high]`` (``(low, high]`` if open)."""

    def parse(text: str) -> float | int:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        try:
            number = finite("the value", value, low=low, high=high, low_open=low_open,
                            integer=integer)
        except ConfigurationError as exc:
            message = str(exc).replace("the value ", "").rsplit(", got ", 1)[0]
            raise argparse.ArgumentTypeError(f"{message}, got {text}") from None
        return int(number) if integer else number

    parse.__name__ = "integer" if integer else "number"
    return parse


def writable_folder(folder: Path, what: str, *, create: bool = False) -> None:
    """Check that an atomic write into ``folder`` will work, before any work is done.

    It writes and removes a probe file, as the atomic write will (``os.access`` lies for
    root).

    Args:
        folder: The folder.
        what: The input to name in the error (e.g. ``"--out out/steady"``).
        create: Create the folder (and its parents) first.

    Raises:
        ConfigurationError: The folder cannot be created or written into.
    """
    probe = folder / temporary_name("probe")
    try:
        if create:
            folder.mkdir(parents=True, exist_ok=True)
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ConfigurationError(
            f"{what}: cannot write into the folder {folder}: {exc.strerror or exc}"
        ) from None


def read_text(path: str | Path, what: str = "file") -> str:
    """The text of ``path`` as UTF-8.

    Raises:
        ConfigurationError: The file cannot be read or is not UTF-8 (one line naming it).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigurationError(f"cannot read {what} {path}: {exc.strerror}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigurationError(
            f"{what} {path} is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
            f"{exc.start})"
        ) from None


#: Numeric attributes of the URDF elements pinhop reads: element tag -> attribute -> count.
_URDF_NUMBERS: dict[str, dict[str, int]] = {
    "origin": {"xyz": 3, "rpy": 3},
    "mass": {"value": 1},
    "inertia": {k: 1 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
    "axis": {"xyz": 3},
    "limit": {"lower": 1, "upper": 1, "effort": 1, "velocity": 1},
    "dynamics": {"damping": 1, "friction": 1},
    "box": {"size": 3},
    "cylinder": {"radius": 1, "length": 1},
    "sphere": {"radius": 1},
    "mimic": {"multiplier": 1, "offset": 1},
    "color": {"rgba": 4},
}

#: The joints of the model layer and what they must be: revolute about the +Z axis.
_SUPPORTED_JOINTS = {"knee": "revolute", "hip": "revolute"}


def _where(element: ElementTree.Element, parents: dict) -> str:
    chain = []
    node: ElementTree.Element | None = element
    while node is not None:
        name = node.get("name")
        chain.append(f"<{node.tag} name='{name}'>" if name else f"<{node.tag}>")
        node = parents.get(node)
    return " ".join(reversed(chain[:-1])) or f"<{element.tag}>"


def check_urdf(path: str | Path) -> ElementTree.Element:
    """Parse ``path`` and refuse what pinhop's model layer does not support.

    Checks: UTF-8 text, well-formed XML with a ``<robot>`` root, every numeric attribute a
    finite number (with the right count), joints ``knee`` and ``hip`` revolute about
    ``0 0 1``, no other movable joint.

    Returns:
        The root element.

    Raises:
        ModelError: One line naming the element and the violated condition.
    """
    path = Path(path)
    try:
        text = read_text(path, "URDF")
    except ConfigurationError as exc:
        raise ModelError(str(exc)) from None
    try:
        root = ElementTree.fromstring(text.encode("utf-8"))
    except ElementTree.ParseError as exc:
        raise ModelError(f"{path}: not a valid XML/URDF file: {exc}") from None
    if root.tag != "robot":
        raise ModelError(f"{path}: the root element is <{root.tag}>, expected <robot>")
    parents = {child: parent for parent in root.iter() for child in parent}
    for element in root.iter():
        for attribute, count in _URDF_NUMBERS.get(element.tag, {}).items():
            raw = element.get(attribute)
            if raw is None:
                continue
            parts = raw.split()
            try:
                values = [float(p) for p in parts]
            except ValueError:
                values = []
            if len(values) != count or not all(math.isfinite(v) for v in values):
                raise ModelError(
                    f"{path}: {_where(element, parents)} {attribute}=\"{raw}\" must be "
                    f"{count} finite number{'s' if count > 1 else ''}"
                )
    joints = root.findall("joint")
    for required in _SUPPORTED_JOINTS:
        if not any(j.get("name") == required for j in joints):
            raise ModelError(f"{path}: required joint '{required}' is missing")
    for joint in joints:
        name, kind = joint.get("name"), joint.get("type")
        expected = _SUPPORTED_JOINTS.get(name or "")
        if expected is None:
            if kind not in ("fixed", None):
                raise ModelError(
                    f"{path}: <joint name='{name}'> is {kind}; pinhop's model has only the "
                    f"revolute joints {', '.join(_SUPPORTED_JOINTS)} (others must be fixed)"
                )
            continue
        if kind != expected:
            raise ModelError(
                f"{path}: <joint name='{name}'> is {kind}, the model needs it {expected}"
            )
        axis = joint.find("axis")
        xyz = [float(v) for v in axis.get("xyz", "1 0 0").split()] if axis is not None \
            else [1.0, 0.0, 0.0]
        if xyz != [0.0, 0.0, 1.0]:
            raise ModelError(
                f"{path}: <joint name='{name}'> <axis xyz=\"{' '.join(f'{v:g}' for v in xyz)}"
                f"\"> must be \"0 0 1\" (the planar model turns about Z)"
            )
    return root
