"""Load the planar hopper from its URDF and read the paper's parameters from the loaded model.

The URDF is the single source of truth: every mass, length, inertia and COM offset used by
the analytic equations (:mod:`pinhop.model.analytic`) is read here from the Pinocchio model,
never typed in a second time.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

from pinhop.errors import ModelError
from pinhop.paths import urdf_path
from pinhop.validation import check_fields, check_urdf

#: Standard gravity used by the paper's simulations [m/s^2].
STANDARD_GRAVITY = 9.81

LINK_NAMES = ("lower_leg", "upper_leg", "body")
JOINT_NAMES = ("knee", "hip")
FOOT_FRAMES = ("foot", "toe", "heel")
END_FRAME = "body_top"


@dataclass(frozen=True)
class LinkParameters:
    """Inertial and geometric parameters of one link (Table I of the paper).

    Attributes:
        name: Link name in the URDF.
        length: Joint-to-joint length l_i [m].
        mass: Mass m_i [kg].
        inertia: Moment of inertia I_i about the link's own COM, axis normal to the plane [kg m^2].
        com_ratio: Position of the COM along the link, as a fraction of ``length`` from the
            link's proximal joint (alpha, beta or gamma of the paper) [-].
    """

    name: str
    length: float
    mass: float
    inertia: float
    com_ratio: float

    def __post_init__(self) -> None:
        """Reject wrong types and non-finite numbers."""
        check_fields(self)  # pinhop.validation


@dataclass(frozen=True)
class RobotParameters:
    """The paper's robot parameters, read from the URDF.

    Attributes:
        lower_leg: Link 1 (ankle F to knee K).
        upper_leg: Link 2 (knee K to hip H).
        body: Link 3 (from the hip H upwards).
        toe_length: l_F1, length of the foot ahead of the ankle [m].
        heel_length: l_F2, length of the foot behind the ankle [m].
        gravity: Magnitude g of gravity, acting along -Y [m/s^2].
    """

    lower_leg: LinkParameters
    upper_leg: LinkParameters
    body: LinkParameters
    toe_length: float
    heel_length: float
    gravity: float = STANDARD_GRAVITY

    def __post_init__(self) -> None:
        """Reject wrong types and non-finite numbers."""
        check_fields(self)  # pinhop.validation

    @property
    def links(self) -> tuple[LinkParameters, LinkParameters, LinkParameters]:
        """The three links in the paper's order (1, 2, 3)."""
        return (self.lower_leg, self.upper_leg, self.body)

    @cached_property
    def total_mass(self) -> float:
        """M = m1 + m2 + m3 [kg]."""
        return self.lower_leg.mass + self.upper_leg.mass + self.body.mass

    @cached_property
    def eta(self) -> tuple[float, float, float]:
        """Mass fractions eta_i = m_i / M [-]."""
        total = self.total_mass
        return tuple(link.mass / total for link in self.links)  # type: ignore[return-value]

    @property
    def alpha(self) -> float:
        """F G1 / l1 [-]."""
        return self.lower_leg.com_ratio

    @property
    def beta(self) -> float:
        """K G2 / l2 [-]."""
        return self.upper_leg.com_ratio

    @property
    def gamma(self) -> float:
        """H G3 / l3 [-]."""
        return self.body.com_ratio

    @cached_property
    def cog_lever_a(self) -> float:
        """A = (alpha eta1 + eta2 + eta3) l1 [m], below eq. (2)."""
        e1, e2, e3 = self.eta
        return (self.alpha * e1 + e2 + e3) * self.lower_leg.length

    @cached_property
    def cog_lever_b(self) -> float:
        """B = (beta eta2 + eta3) l2 [m], below eq. (2)."""
        _, e2, e3 = self.eta
        return (self.beta * e2 + e3) * self.upper_leg.length

    @cached_property
    def cog_lever_c(self) -> float:
        """C = gamma eta3 l3 [m], below eq. (2)."""
        return self.gamma * self.eta[2] * self.body.length

    def table(self) -> str:
        """The parameters as a readable text table (SI units)."""
        rows = [f"{'link':<10} {'l [m]':>8} {'m [kg]':>8} {'I [kg m^2]':>11} {'COM ratio':>10}"]
        for symbol, link in zip(("alpha", "beta", "gamma"), self.links, strict=True):
            rows.append(
                f"{link.name:<10} {link.length:8.4f} {link.mass:8.4f} {link.inertia:11.5f} "
                f"{link.com_ratio:10.5f}  ({symbol})"
            )
        rows.append(
            f"foot: l_F1 = {self.toe_length:.3f} m ahead, l_F2 = {self.heel_length:.3f} m behind"
        )
        rows.append(
            f"M = {self.total_mass:.4f} kg, g = {self.gravity:.4f} m/s^2, "
            f"a = {self.cog_lever_a:.5f} m, b = {self.cog_lever_b:.5f} m, "
            f"c = {self.cog_lever_c:.5f} m"
        )
        return "\n".join(rows)


@dataclass(frozen=True, eq=False)
class Robot:
    """The loaded robot: Pinocchio model, geometry and the paper's parameters.

    The Pinocchio configuration is ``q = (X_F, Y_F, cos theta1, sin theta1, theta12, theta23)``
    (planar root joint at the ankle F, then knee and hip); the velocity is
    ``v = (vx, vy, theta1dot, theta12dot, theta23dot)`` with ``(vx, vy)`` the ankle velocity in
    the lower-leg frame (Pinocchio's convention for the planar joint). Use
    :mod:`pinhop.model.coordinates` to convert from and to the paper's coordinates.

    One source of truth: :attr:`params` follows the model. The links' lengths, masses,
    inertias and COM ratios are read from the URDF at load; gravity is read from
    ``model.gravity`` at every access, so after ``robot.model.gravity`` changes the planners
    (which key their caches on the parameters) use the new g. Robots compare by identity.

    Attributes:
        model: Pinocchio model, gravity along -Y.
        visual_model: Pinocchio geometry model of the visual shapes.
        loaded_params: The parameters read from the URDF at load (with the load's gravity).
        urdf: Path of the URDF loaded.
        frame_ids: Frame indices by name (ankle = "foot", "toe", "heel", links, "body_top").
    """

    model: pin.Model
    visual_model: pin.GeometryModel
    loaded_params: RobotParameters
    urdf: Path
    frame_ids: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Reject fields of the wrong type."""
        check_fields(self)  # pinhop.validation

    @property
    def params(self) -> RobotParameters:
        """The paper's parameters, with the gravity the model has now.

        ``gravity`` is the magnitude of ``model.gravity`` (the planners take it along -Y; a
        simulator may tilt the model's gravity to stand for a slope).

        Raises:
            ModelError: ``model.gravity`` is zero or not finite.
        """
        cache = self.__dict__
        current = cache.get("_params", self.loaded_params)
        gravity = cache.get("_gravity")
        if gravity is None:
            # the model's gravity (a reference that keeps the model alive) and a numpy view of
            # its memory: reading the view skips Pinocchio's bindings (~4 us per access)
            motion = self.model.gravity
            gravity = cache["_gravity"] = (motion, motion.vector)
        gx, gy, gz, _, _, _ = gravity[1].tolist()
        if gx == 0.0 and gz == 0.0 and -gy == current.gravity:
            return current
        magnitude = math.sqrt(gx * gx + gy * gy + gz * gz)
        if magnitude == current.gravity:
            return current
        if not (math.isfinite(magnitude) and magnitude > 0.0):
            raise ModelError(
                f"robot.model.gravity must be finite and nonzero, got ({gx}, {gy}, {gz}) m/s^2"
            )
        current = dataclasses.replace(current, gravity=magnitude)
        self.__dict__["_params"] = current  # derived data, not a field (the robot is frozen)
        return current

    @property
    def ankle_frame(self) -> int:
        """Frame index of the ankle point F (the point contact of the paper's flight model)."""
        return self.frame_ids["foot"]

    def create_data(self) -> pin.Data:
        """A fresh Pinocchio data buffer for this model."""
        return self.model.createData()

    def scratch_data(self) -> pin.Data:
        """A data buffer this thread reuses (created once per thread and robot).

        For functions that copy out what they need before returning (no result may be a
        view into it): creating a ``pin.Data`` costs more than the algorithms run on it.
        """
        local = self.__dict__.get("_scratch")
        if local is None:
            local = self.__dict__.setdefault("_scratch", threading.local())
        data = getattr(local, "data", None)
        if data is None:
            data = local.data = self.model.createData()
        return data

    @cached_property
    def limited_joints(self) -> tuple[tuple[str, int], ...]:
        """(name, index in q) of the joints with position limits (knee, hip)."""
        model = self.model
        return tuple(
            (joint, int(model.joints[model.getJointId(joint)].idx_q)) for joint in JOINT_NAMES
        )

    def __str__(self) -> str:
        """A readable summary with the parameter table."""
        return (
            f"planar hopper from {self.urdf.name}: nq = {self.model.nq}, nv = {self.model.nv}\n"
            + self.params.table()
        )


def _frame_id(model: pin.Model, name: str, urdf: Path) -> int:
    if not model.existFrame(name):
        raise ModelError(f"{urdf}: required link/frame '{name}' is missing")
    return model.getFrameId(name)


def _link_parameters(
    model: pin.Model, urdf: Path, name: str, joint_id: int, length: float
) -> LinkParameters:
    inertia = model.inertias[joint_id]
    mass = float(inertia.mass)
    if not (math.isfinite(mass) and mass > 0.0):
        raise ModelError(f"{urdf}: link '{name}' has non-positive mass {mass} kg")
    izz = float(inertia.inertia[2, 2])
    if not (math.isfinite(izz) and izz > 0.0):
        raise ModelError(f"{urdf}: link '{name}' has non-positive inertia izz = {izz} kg m^2")
    eig = np.linalg.eigvalsh(inertia.inertia)
    if eig.min() <= 0.0:
        raise ModelError(
            f"{urdf}: link '{name}' has an inertia tensor that is not positive definite "
            f"(smallest eigenvalue {eig.min():.3g} kg m^2)"
        )
    lever = np.asarray(inertia.lever)
    if abs(lever[1]) > 1e-12 or abs(lever[2]) > 1e-12:
        raise ModelError(
            f"{urdf}: link '{name}' has its COM off the link axis (y, z = {lever[1]:.3g}, "
            f"{lever[2]:.3g} m); the paper's model needs it on the x axis"
        )
    ratio = float(lever[0]) / length
    if not 0.0 < ratio < 1.0:
        raise ModelError(
            f"{urdf}: link '{name}' has its COM at {lever[0]:.4g} m, "
            f"outside (0, l = {length:.4g} m)"
        )
    return LinkParameters(name=name, length=length, mass=mass, inertia=izz, com_ratio=ratio)


def load_robot(urdf: str | Path | None = None, gravity: float = STANDARD_GRAVITY) -> Robot:
    """Load the planar hopper with a floating planar base and gravity along -Y.

    Args:
        urdf: URDF to load; defaults to the ``planar_hopper.urdf`` shipped with pinhop.
        gravity: Magnitude of gravity [m/s^2], applied along -Y.

    Returns:
        The robot, with its parameters read from the model.

    Raises:
        ModelError: The file is missing or unreadable, lacks a required link, joint or frame,
            or has a non-positive mass or inertia.
    """
    path = Path(urdf) if urdf is not None else urdf_path()
    if not path.is_file():
        raise ModelError(f"URDF file not found: {path}")
    if not (isinstance(gravity, int | float) and math.isfinite(gravity) and gravity > 0.0):
        raise ModelError(f"gravity must be a positive finite number, got {gravity}")
    # check first: urdfdom prints its own errors to stderr before Pinocchio raises
    check_urdf(path)  # UTF-8, XML, numeric attributes, supported joints (one-line errors)
    try:
        model = pin.buildModelFromUrdf(str(path), pin.JointModelPlanar())
        visual_model = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.VISUAL)
    except (ValueError, RuntimeError) as exc:
        raise ModelError(f"{path}: Pinocchio could not parse the URDF: {exc}") from exc
    model.gravity.linear = np.array([0.0, -gravity, 0.0])

    for joint in JOINT_NAMES:
        if not model.existJointName(joint):
            raise ModelError(f"{path}: required joint '{joint}' is missing")
    if model.njoints != 4 or model.nq != 6 or model.nv != 5:
        raise ModelError(
            f"{path}: expected a chain lower_leg -knee- upper_leg -hip- body "
            f"(nq = 6, nv = 5 with the planar root), got nq = {model.nq}, nv = {model.nv}"
        )
    frame_ids = {
        name: _frame_id(model, name, path) for name in (*LINK_NAMES, *FOOT_FRAMES, END_FRAME)
    }
    knee = model.getJointId("knee")
    hip = model.getJointId("hip")
    for name, joint_id in zip(LINK_NAMES, (1, knee, hip), strict=True):
        if model.frames[frame_ids[name]].parentJoint != joint_id:
            raise ModelError(f"{path}: link '{name}' is not where the chain expects it")

    l1 = float(np.linalg.norm(model.jointPlacements[knee].translation))
    l2 = float(np.linalg.norm(model.jointPlacements[hip].translation))
    l3 = float(np.linalg.norm(model.frames[frame_ids[END_FRAME]].placement.translation))
    for name, length in zip(LINK_NAMES, (l1, l2, l3), strict=True):
        if not length > 0.0:
            raise ModelError(f"{path}: link '{name}' has zero length")
    links = [
        _link_parameters(model, path, name, joint_id, length)
        for name, joint_id, length in zip(LINK_NAMES, (1, knee, hip), (l1, l2, l3), strict=True)
    ]
    toe = model.frames[frame_ids["toe"]].placement
    heel = model.frames[frame_ids["heel"]].placement
    ankle = model.frames[frame_ids["foot"]].placement
    toe_length = float(np.linalg.norm(toe.translation - ankle.translation))
    heel_length = float(np.linalg.norm(heel.translation - ankle.translation))
    if not (toe_length > 0.0 and heel_length > 0.0):
        raise ModelError(f"{path}: toe and heel frames must lie away from the ankle frame")
    params = RobotParameters(
        lower_leg=links[0],
        upper_leg=links[1],
        body=links[2],
        toe_length=toe_length,
        heel_length=heel_length,
        gravity=gravity,
    )
    return Robot(
        model=model, visual_model=visual_model, loaded_params=params, urdf=path,
        frame_ids=frame_ids,
    )
