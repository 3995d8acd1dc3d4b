"""A simulated robot that differs from the controller's model.

The controller plans with the nominal :class:`~pinhop.model.robot.Robot`; the simulator may
carry another one, :func:`perturbed_robot` of a :class:`RobotMismatch`: a copy of the
Pinocchio model with the masses, COM positions, rotational inertias, link lengths and drive
limits changed. Its :class:`~pinhop.model.robot.RobotParameters` follow the changed model
(lengths, masses, inertias, COM ratios along the links; a COM offset across a link is in
the model only); the simulator's dynamics come from the model.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pinhop.errors import ConfigurationError
from pinhop.model.robot import Robot

#: The links in the order of every 3-tuple here (Pinocchio joints 1, 2, 3).
LINKS = ("lower_leg", "upper_leg", "body")


def _scales(name: str, value: object, count: int, low: float, high: float) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"RobotMismatch.{name} must be {count} numbers, got {value!r}") \
            from exc
    if len(values) != count or not all(math.isfinite(x) and low <= x <= high for x in values):
        raise ConfigurationError(
            f"RobotMismatch.{name} must be {count} factors in [{low}, {high}], got {value!r}"
        )
    return values


@dataclass(frozen=True)
class RobotMismatch:
    """How the simulated robot differs from the nominal one (factors are relative).

    Attributes:
        mass_scale: Mass factors (lower leg, upper leg, body) [-]; the rotational inertia
            about the COM scales with the mass (a denser link of the same shape).
        inertia_scale: Further factors on the rotational inertias about the COMs [-].
        com_offset: Shift of each link's COM in its joint frame, ((x, y) per link) [m]: x along
            the link's axis, y across it.
        length_scale: Factors on the lower and upper leg lengths [-] (the knee and hip
            positions; the COMs keep their ratio along the link).
        effort_scale: Factors on the knee and hip torque limits [-].
        speed_scale: Factors on the knee and hip speed limits [-].
    """

    mass_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    inertia_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    com_offset: tuple[tuple[float, float], ...] = ((0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    length_scale: tuple[float, float] = (1.0, 1.0)
    effort_scale: tuple[float, float] = (1.0, 1.0)
    speed_scale: tuple[float, float] = (1.0, 1.0)

    def __post_init__(self) -> None:
        """Validate every factor (finite, in a plausible range) and the COM offsets."""
        for name, count, low, high in (
            ("mass_scale", 3, 0.2, 5.0), ("inertia_scale", 3, 0.2, 5.0),
            ("length_scale", 2, 0.5, 2.0), ("effort_scale", 2, 0.01, 100.0),
            ("speed_scale", 2, 0.01, 100.0),
        ):
            object.__setattr__(self, name, _scales(name, getattr(self, name), count, low, high))
        try:
            offsets = tuple(tuple(float(c) for c in pair) for pair in self.com_offset)
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(
                f"RobotMismatch.com_offset must be 3 pairs (x, y) [m], got {self.com_offset!r}"
            ) from exc
        if len(offsets) != 3 or not all(
            len(p) == 2 and all(math.isfinite(c) and abs(c) <= 0.1 for c in p) for p in offsets
        ):
            raise ConfigurationError(
                "RobotMismatch.com_offset must be 3 pairs (x, y) of at most 0.1 m, "
                f"got {self.com_offset!r}"
            )
        object.__setattr__(self, "com_offset", offsets)

    @classmethod
    def body(cls, mass: float = 1.0, com: tuple[float, float] = (0.0, 0.0)) -> RobotMismatch:
        """Only the body (link 3) differs: mass factor and COM shift [m]."""
        return cls(mass_scale=(1.0, 1.0, mass), com_offset=((0.0, 0.0), (0.0, 0.0), com))

    @classmethod
    def all_links(cls, mass: float) -> RobotMismatch:
        """Every link's mass times ``mass``."""
        return cls(mass_scale=(mass, mass, mass))

    @property
    def nominal(self) -> bool:
        """True when nothing differs."""
        return self == RobotMismatch()


def perturbed_robot(robot: Robot, mismatch: RobotMismatch) -> Robot:
    """A copy of ``robot`` whose model differs by ``mismatch`` (``robot`` is untouched)."""
    if mismatch.nominal:
        return robot
    model = pin.Model(robot.model)
    lengths = [robot.params.lower_leg.length, robot.params.upper_leg.length]
    for j, link in enumerate(LINKS, start=1):
        inertia = model.inertias[j]
        k = j - 1
        lever = np.array(inertia.lever, dtype=float)
        if k < 2:
            lever = lever * mismatch.length_scale[k]
        dx, dy = mismatch.com_offset[k]
        lever[0] += dx
        lever[1] += dy
        scale = mismatch.mass_scale[k] * mismatch.inertia_scale[k]
        rotational = np.array(inertia.inertia, dtype=float) * scale
        mass = float(inertia.mass) * mismatch.mass_scale[k]
        if not (mass > 0.0 and np.linalg.eigvalsh(rotational).min() > 0.0):
            raise ConfigurationError(f"RobotMismatch gives link {link!r} no mass or inertia")
        model.inertias[j] = pin.Inertia(mass, lever, rotational)
    for j in (2, 3):  # knee at the lower leg's end, hip at the upper leg's
        placement = model.jointPlacements[j]
        translation = np.array(placement.translation, dtype=float) * mismatch.length_scale[j - 2]
        model.jointPlacements[j] = pin.SE3(placement.rotation, translation)
        lengths[j - 2] *= mismatch.length_scale[j - 2]
    for dof, k in ((3, 0), (4, 1)):
        model.effortLimit[dof] = float(model.effortLimit[dof]) * mismatch.effort_scale[k]
        model.velocityLimit[dof] = float(model.velocityLimit[dof]) * mismatch.speed_scale[k]
    params = robot.loaded_params
    links = []
    for j, link in enumerate((params.lower_leg, params.upper_leg, params.body), start=1):
        length = lengths[j - 1] if j < 3 else link.length
        inertia = model.inertias[j]
        links.append(dataclasses.replace(
            link, length=length, mass=float(inertia.mass),
            inertia=float(inertia.inertia[2, 2]),
            com_ratio=float(inertia.lever[0]) / length,  # the offset across is not in it
        ))
    params = dataclasses.replace(params, lower_leg=links[0], upper_leg=links[1], body=links[2])
    return dataclasses.replace(robot, model=model, loaded_params=params)
