"""The flight planner's inputs: objectives, touch-down foot motion, clearance, settings."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from pinhop.errors import ConfigurationError, InfeasibleHopError
from pinhop.options import Option


class Update(Option):
    """How theta3dot_td is updated between passes (:class:`FlightSettings`)."""

    SECANT = "secant"
    PAPER = "paper"


class Zeta3Star(Option):
    """Where zeta3*, zeta3dot* of eqs. (23), (25) come from (:class:`FlightSettings`)."""

    APPROX = "approx"
    PREVIOUS = "previous"


class ClearanceTime(Option):
    """Named clearance times t* (:class:`Clearance`); a fraction of T_fl is the third way."""

    MIDPOINT = "midpoint"
    APEX = "apex"

# ---------------------------------------------------------------------------------------------
# Inputs


def require_finite(owner: object, *names: str) -> None:
    """Raise ConfigurationError unless each named attribute is a finite real number."""
    for name in names:
        value = getattr(owner, name)
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(
            value
        ):
            raise ConfigurationError(
                f"{type(owner).__name__}.{name} must be a finite number, got {value!r}"
            )


@dataclass(frozen=True)
class HopObjective:
    """The objective locomotion parameters of one hop (section 3.2.3).

    Attributes:
        velocity: Forward velocity nu of the COG in flight [m/s]; must be positive.
        step_length: Step length lambda, foothold X minus take-off foot X [m].
        step_height: Stepping height delta, foothold Y minus take-off foot Y [m].
    """

    velocity: float
    step_length: float
    step_height: float

    def __post_init__(self) -> None:
        """Reject non-finite values and a velocity the strategy cannot realise."""
        require_finite(self, "velocity", "step_length", "step_height")
        if self.velocity <= 0.0:
            raise InfeasibleHopError(
                f"forward velocity must be positive, got {self.velocity} m/s: the paper's "
                "strategy cannot hop in place or backwards (eq. (12) divides by nu)"
            )


@dataclass(frozen=True)
class FootMotion:
    """Velocity and acceleration of the foot F at touch-down, world frame.

    The defaults are section 4.1's: Xdot_F = -1 m/s (a backward kick), Ydot_F = 0,
    Xddot_F = 0, Yddot_F = -2 g with the g of the robot planned for (``yddot=None``), so
    ``FootMotion()`` and ``foot_motion=None`` plan the same flight whatever the gravity.

    Attributes:
        xdot: Xdot_F^td [m/s].
        ydot: Ydot_F^td [m/s].
        xddot: Xddot_F^td [m/s^2].
        yddot: Yddot_F^td [m/s^2]; ``None``: -2 g of the robot (resolved by the planner,
            whose plans record the number in ``FlightPlan.foot_motion``).
    """

    xdot: float = -1.0
    ydot: float = 0.0
    xddot: float = 0.0
    yddot: float | None = None

    def __post_init__(self) -> None:
        """Reject non-finite values."""
        require_finite(self, "xdot", "ydot", "xddot")
        if self.yddot is not None:
            require_finite(self, "yddot")

    @classmethod
    def section_4_1(cls, gravity: float) -> FootMotion:
        """Section 4.1's foot motion for gravity ``g``: (-1 m/s, 0, 0, -2 g)."""
        return cls(-1.0, 0.0, 0.0, -2.0 * gravity)

    def resolved(self, gravity: float) -> FootMotion:
        """This motion with ``yddot=None`` replaced by -2 ``gravity``."""
        if self.yddot is not None:
            return self
        return FootMotion(self.xdot, self.ydot, self.xddot, -2.0 * gravity)

    @classmethod
    def from_kick_factors(
        cls,
        k1: float,
        k2: float,
        k3: float,
        k4: float,
        cog_velocity: tuple[float, float],
        cog_acceleration: tuple[float, float],
    ) -> FootMotion:
        """The foot motion of the paper's kick factors (section 3.2.3), all at touch-down.

        Args:
            k1: Xdot_F / Xdot_G [-].
            k2: Ydot_F / Ydot_G [-].
            k3: Xddot_F / Xddot_G [-].
            k4: Yddot_F / Yddot_G [-].
            cog_velocity: (Xdot_G, Ydot_G) at touch-down [m/s].
            cog_acceleration: (Xddot_G, Yddot_G) at touch-down [m/s^2], (0, -g) in flight.
        """
        return cls(
            k1 * cog_velocity[0],
            k2 * cog_velocity[1],
            k3 * cog_acceleration[0],
            k4 * cog_acceleration[1],
        )


@dataclass(frozen=True)
class KickFactors:
    """Touch-down foot motion relative to the COG's (section 3.2.3), resolved by the planner.

    The defaults (k1 = -1, k2 = 0, k3 = 0, k4 = 2) give section 4.1's foot motion when
    nu = 1 m/s: Xdot_F = -nu, Ydot_F = 0, Xddot_F = 0, Yddot_F = -2 g.

    Attributes:
        k1: Xdot_F^td / Xdot_G^td [-].
        k2: Ydot_F^td / Ydot_G^td [-].
        k3: Xddot_F^td / Xddot_G^td [-] (no effect: Xddot_G = 0 in flight).
        k4: Yddot_F^td / Yddot_G^td [-].
    """

    k1: float = -1.0
    k2: float = 0.0
    k3: float = 0.0
    k4: float = 2.0

    def __post_init__(self) -> None:
        """Reject non-finite values."""
        require_finite(self, "k1", "k2", "k3", "k4")


@dataclass(frozen=True)
class Clearance:
    """The foot pull-up target: height Y_F* at time t* (eqs. 18-27).

    Attributes:
        foot_height: Height of the foot at t* above the take-off foot height y0 [m]; the
            absolute target is ``y0 + foot_height`` (the paper's Y_F^des* with y0 = 0).
        time: ``None`` or ``"midpoint"`` for t* = T_fl / 2 (section 4.1), ``"apex"`` for the
            COG apex t* = Ydot_G^to / g (eq. 19), or a float in (0, 1): t* as a fraction of
            T_fl.
    """

    foot_height: float = 0.05
    time: ClearanceTime | str | float | None = None

    def __post_init__(self) -> None:
        """Validate the target."""
        require_finite(self, "foot_height")
        t = self.time
        if t is None:
            return
        if isinstance(t, str) and t in ClearanceTime.__members__.values():
            object.__setattr__(self, "time", ClearanceTime(t))
            return
        if isinstance(t, numbers.Real) and not isinstance(t, bool) and 0.0 < t < 1.0:
            return
        raise ConfigurationError(
            f"Clearance.time must be None, 'midpoint', 'apex' or a fraction of T_fl in (0, 1), "
            f"got {t!r}"
        )


@dataclass(frozen=True)
class FlightSettings:
    """How the touch-down body rate theta3dot_td is iterated.

    Attributes:
        update: ``"paper"``: theta3dot_td += (theta3_td - theta3_real) / T_fl (section 3.2.3,
            converges linearly, about x0.24 per pass in section 4.1); ``"secant"``: a secant
            step on the same residual after one paper step (superlinear).
        max_passes: Most passes (plans evaluated). ``None``: 2 for ``"paper"`` (the paper's
            n = 2; the plan after the last pass is returned whatever its residual), 12 for
            ``"secant"`` (which raises :class:`InfeasibleHopError` if not converged by then).
        tolerance: Stop when |theta3_real - theta3_td| < tolerance [rad].
        ground_tolerance: How far the planned foot may dip below min(take-off, touch-down foot
            height) [m]. Ydot_F^td = 0 with Yddot_F^td < 0 makes touch-down a local maximum of
            the foot height, so the foot rises into the foothold from slightly below it
            (about 0.1 mm in section 4.1); 1 mm accepts that and rejects real collisions.
        zeta3_star: ``"approx"``: zeta3*, zeta3dot* in eqs. (23), (25) from the uncorrected
            plan (the paper); ``"previous"``: from the previous pass's corrected plan (closer
            apex; pass 1 uses the paper's approximation).
    """

    update: Update | str = Update.SECANT
    max_passes: int | None = None
    tolerance: float = 1e-6
    ground_tolerance: float = 1e-3
    zeta3_star: Zeta3Star | str = Zeta3Star.APPROX

    def __post_init__(self) -> None:
        """Validate the settings."""
        object.__setattr__(self, "update", Update.parse(self.update, "FlightSettings.update"))
        object.__setattr__(
            self, "zeta3_star", Zeta3Star.parse(self.zeta3_star, "FlightSettings.zeta3_star")
        )
        if self.max_passes is not None and (
            not isinstance(self.max_passes, int) or isinstance(self.max_passes, bool)
            or self.max_passes < 1
        ):
            raise ConfigurationError(
                "FlightSettings.max_passes must be a positive integer or None, "
                f"got {self.max_passes!r}"
            )
        require_finite(self, "tolerance", "ground_tolerance")
        if not self.tolerance > 0.0:
            raise ConfigurationError(
                f"FlightSettings.tolerance must be positive, got {self.tolerance!r} rad"
            )
        if not self.ground_tolerance >= 0.0:
            raise ConfigurationError(
                f"FlightSettings.ground_tolerance must be >= 0 m, got {self.ground_tolerance!r}"
            )

    @property
    def pass_limit(self) -> int:
        """The effective maximum number of passes."""
        if self.max_passes is not None:
            return self.max_passes
        return 2 if self.update == Update.PAPER else 12
