"""Position limits of the knee and hip, read from the URDF, and the shape check."""

from __future__ import annotations

import math
from dataclasses import dataclass

from pinhop.errors import InfeasibleHopError
from pinhop.model.coordinates import Shape
from pinhop.model.robot import Robot


@dataclass(frozen=True)
class JointLimits:
    """Position limits of the two flight joints [rad] (from the URDF)."""

    knee: tuple[float, float]
    hip: tuple[float, float]

    @classmethod
    def from_robot(cls, robot: Robot) -> JointLimits:
        """Read the limits of joints ``knee`` and ``hip`` from the Pinocchio model."""
        model = robot.model
        out = []
        for joint in ("knee", "hip"):
            iq = model.joints[model.getJointId(joint)].idx_q
            out.append((float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])))
        return cls(knee=out[0], hip=out[1])

    def check_shape(self, which: str, shape: Shape) -> None:
        """Raise :class:`InfeasibleHopError` if a boundary shape leaves the limits.

        Args:
            which: "take-off" or "touch-down" (for the message).
            shape: The shape.
        """
        if (
            self.knee[0] <= shape.theta12 <= self.knee[1]
            and self.hip[0] <= shape.theta23 <= self.hip[1]
        ):
            return
        for name, value, (lo, hi) in (
            ("knee angle theta12", shape.theta12, self.knee),
            ("hip angle theta23", shape.theta23, self.hip),
        ):
            if not lo <= value <= hi:
                raise InfeasibleHopError(
                    f"unreachable configuration: the {which} {name} = {math.degrees(value):.2f} "
                    f"deg is outside its URDF limits [{math.degrees(lo):.2f}, "
                    f"{math.degrees(hi):.2f}] deg"
                )

    def check_trajectory(
        self, knee_span: tuple[float, float], hip_span: tuple[float, float]
    ) -> None:
        """Raise :class:`InfeasibleHopError` if the planned joint spans leave the limits.

        Args:
            knee_span: (min, max) of zeta12 over the flight [rad].
            hip_span: (min, max) of zeta23 over the flight [rad].
        """
        for name, (zmin, zmax), (lo, hi) in (
            ("knee", knee_span, self.knee),
            ("hip", hip_span, self.hip),
        ):
            if zmin < lo or zmax > hi:
                raise InfeasibleHopError(
                    f"unreachable trajectory: the {name} angle spans "
                    f"[{math.degrees(zmin):.2f}, {math.degrees(zmax):.2f}] deg in flight, "
                    f"outside its URDF limits [{math.degrees(lo):.2f}, "
                    f"{math.degrees(hi):.2f}] deg"
                )
