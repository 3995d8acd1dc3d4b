"""Fit the COG ratios alpha, beta, gamma to the four numbers of the paper's section 4.1.

The paper gives Table I (lengths, masses, inertias) but not where each link's centre of mass
lies (F G1 = alpha l1, K G2 = beta l2, H G3 = gamma l3). Section 4.1 reports four results of
its planner: T_fl = 0.2 s, theta3dot_td = -0.74 rad/s (n = 2), mu_G^to = -0.255 kg m^2/s and
T_st = 0.2 s. :func:`calibrate` finds the alpha, beta, gamma for which this package's planner
reproduces them, with ``scipy.optimize.least_squares``.

Reading of the paper assumed (every choice is the planner's default reading, see
:mod:`pinhop.planning.flight`):

* g = 9.81 m/s^2; Table I's I_i about each link's own COG; eqs. (3)/(16) with the corrected
  signs (ERRATA items 1-2) and the corrected pull-up quadratic (item 3) with the
  knee-preserving root.
* Section 4.1's inputs: nu = 1 m/s, lambda = 0.4 m, delta = 0; shapes (42, -9.5, 90) deg at
  take-off and (44, -42.5, 80) deg at touch-down; Xdot_F^td = -1 m/s, Ydot_F^td = 0,
  Xddot_F^td = 0, Yddot_F^td = -2 g; Y_F* = 0.05 m at t* = T_fl / 2, with zeta3* ~ theta3*
  taken from the uncorrected plan; take-off foot at rest at the origin.
* theta3dot_td "(n = 2)" is the touch-down rate of the second pass: estimate (15), then one
  paper update theta3dot_td += (theta3_td - theta3_real) / T_fl. mu_G^to is that pass's.
* T_st is eq. (28) in steady state: T_st = (X_G^to(next) - X_G^td) / nu, the next take-off
  having the same take-off shape with the foot at lambda. Then T_fl + T_st = lambda / nu
  exactly, so the fourth number repeats the first: three independent equations for three
  unknowns, and the fit is exact.
* Residuals are divided by one unit of the last printed digit (0.1 s, 0.01 rad/s,
  0.001 kg m^2/s, 0.1 s): a scaled residual below 0.5 reproduces the printed number.

beta is weakly determined (the four numbers barely depend on it); the fit is nevertheless
unique from any start in the box tried by the tests.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from pinhop.atomic import atomic_path
from pinhop.errors import ConfigurationError, PinhopError
from pinhop.model.analytic import cog_offset
from pinhop.model.robot import RobotParameters, load_robot
from pinhop.planning.flight import (
    PAPER_OBJECTIVE,
    PAPER_TAKEOFF,
    PAPER_TOUCHDOWN,
    Clearance,
    FlightPlanner,
    FlightSettings,
)

#: The quantities fitted, in order.
QUANTITIES = ("T_fl", "theta3dot_td", "mu_G", "T_st")
#: Units of the quantities.
UNITS = ("s", "rad/s", "kg m^2/s", "s")


@dataclass(frozen=True)
class PaperTargets:
    """Section 4.1's reported numbers and the unit of their last printed digit.

    Attributes:
        values: (T_fl [s], theta3dot_td at n = 2 [rad/s], mu_G^to [kg m^2/s], T_st [s]).
        precision: One unit of the last printed digit of each value (same units).
    """

    values: tuple[float, float, float, float] = (0.2, -0.74, -0.255, 0.2)
    precision: tuple[float, float, float, float] = (0.1, 0.01, 0.001, 0.1)


@dataclass(frozen=True)
class CalibrationResult:
    """The fitted COG ratios and how well they reproduce the paper.

    Attributes:
        alpha: F G1 / l1 [-].
        beta: K G2 / l2 [-].
        gamma: H G3 / l3 [-].
        predicted: The four quantities with the fitted ratios (order of ``QUANTITIES``).
        targets: The paper's numbers and precisions fitted to.
        scaled_residuals: (predicted - paper) / precision [-].
        success: Whether ``least_squares`` reported convergence.
        evaluations: Number of model evaluations.
        message: ``least_squares``'s status message.
    """

    alpha: float
    beta: float
    gamma: float
    predicted: tuple[float, float, float, float]
    targets: PaperTargets
    scaled_residuals: tuple[float, float, float, float]
    success: bool
    evaluations: int
    message: str

    @property
    def ratios(self) -> tuple[float, float, float]:
        """(alpha, beta, gamma)."""
        return (self.alpha, self.beta, self.gamma)

    def table(self) -> str:
        """A readable report of the fit and its residuals."""
        rows = [
            f"alpha = {self.alpha:.6f}   beta = {self.beta:.6f}   gamma = {self.gamma:.6f}",
            f"{'quantity':<14} {'paper':>10} {'fit':>14} {'unit':<9} {'(fit-paper)/digit':>18}",
        ]
        for name, unit, paper, fit, res in zip(
            QUANTITIES, UNITS, self.targets.values, self.predicted, self.scaled_residuals,
            strict=True,
        ):
            rows.append(f"{name:<14} {paper:>10g} {fit:>14.8f} {unit:<9} {res:>18.2e}")
        rows.append(f"least_squares: {self.message} ({self.evaluations} evaluations)")
        return "\n".join(rows)


def with_com_ratios(
    params: RobotParameters, alpha: float, beta: float, gamma: float
) -> RobotParameters:
    """A copy of ``params`` with the three COG ratios replaced."""
    for name, value in (("alpha", alpha), ("beta", beta), ("gamma", gamma)):
        if not (math.isfinite(value) and 0.0 < value < 1.0):
            raise ConfigurationError(f"{name} must lie in (0, 1), got {value}")
    return replace(
        params,
        lower_leg=replace(params.lower_leg, com_ratio=alpha),
        upper_leg=replace(params.upper_leg, com_ratio=beta),
        body=replace(params.body, com_ratio=gamma),
    )


#: The paper's algorithm: estimate (15) and one update (n = 2). The ground check is not part
#: of the reported numbers, so it is relaxed here.
_PAPER_SETTINGS = FlightSettings(update="paper", max_passes=2, ground_tolerance=1.0)


def paper_numbers(params: RobotParameters) -> tuple[float, float, float, float]:
    """(T_fl, theta3dot_td at n = 2, mu_G^to, T_st) of section 4.1 for these parameters."""
    plan = FlightPlanner(params).plan(
        PAPER_OBJECTIVE,
        PAPER_TAKEOFF,
        PAPER_TOUCHDOWN,
        clearance=Clearance(0.05),
        settings=_PAPER_SETTINGS,
    )
    # eq. (28) in steady state: next take-off with the same shape and the foot at lambda
    lam, nu = PAPER_OBJECTIVE.step_length, PAPER_OBJECTIVE.velocity
    x_to_next = lam + cog_offset(
        params, PAPER_TAKEOFF.theta12, PAPER_TAKEOFF.theta23, PAPER_TAKEOFF.theta3
    )[0]
    x_td = lam + cog_offset(
        params, PAPER_TOUCHDOWN.theta12, PAPER_TOUCHDOWN.theta23, PAPER_TOUCHDOWN.theta3
    )[0]
    t_st = (x_to_next - x_td) / nu
    return (plan.T_fl, plan.theta3dot_td, plan.mu_G, float(t_st))


def calibrate(
    params: RobotParameters | None = None,
    start: tuple[float, float, float] = (0.5, 0.5, 0.1),
    targets: PaperTargets | None = None,
) -> CalibrationResult:
    """Fit alpha, beta, gamma so that the planner reproduces section 4.1's four numbers.

    Args:
        params: Table I parameters (COG ratios ignored); default: the shipped URDF's.
        start: Initial (alpha, beta, gamma).
        targets: The numbers to fit; default: the paper's.

    Returns:
        The fit.

    Raises:
        PinhopError: The planner fails at the start point.
    """
    params = load_robot().params if params is None else params
    targets = PaperTargets() if targets is None else targets
    values = np.asarray(targets.values)
    scale = np.asarray(targets.precision)

    def residuals(x: np.ndarray) -> np.ndarray:
        try:
            got = paper_numbers(with_com_ratios(params, *map(float, x)))
        except PinhopError:
            # outside the region where section 4.1 can be planned: push back towards it
            return np.full(4, 1e3)
        return (np.asarray(got) - values) / scale

    paper_numbers(with_com_ratios(params, *start))  # raise early on a bad start
    fit = least_squares(
        residuals,
        np.asarray(start, dtype=float),
        bounds=([1e-6] * 3, [1.0 - 1e-6] * 3),
        x_scale=np.array([0.1, 0.1, 0.01]),
        xtol=1e-14,
        ftol=1e-14,
        gtol=1e-14,
    )
    alpha, beta, gamma = (float(v) for v in fit.x)
    predicted = paper_numbers(with_com_ratios(params, alpha, beta, gamma))
    return CalibrationResult(
        alpha=alpha,
        beta=beta,
        gamma=gamma,
        predicted=predicted,
        targets=targets,
        scaled_residuals=tuple(float(r) for r in (np.asarray(predicted) - values) / scale),  # type: ignore[arg-type]
        success=bool(fit.success),
        evaluations=int(fit.nfev),
        message=str(fit.message),
    )


_INERTIAL_ORIGIN = re.compile(
    r'(<link name="(?P<link>lower_leg|upper_leg|body)">\s*<inertial>\s*<origin xyz=")'
    r'(?P<x>[^ "]+)( [^"]*")'
)


def write_urdf_with_ratios(
    source: Path, target: Path, result: CalibrationResult, digits: int = 5
) -> None:
    """Copy ``source`` to ``target`` with the three inertial origins set from ``result``.

    The origin of link i is ``ratio_i * l_i`` along the link's x axis, rounded to ``digits``
    significant digits of the ratio. Written atomically (temporary file, then rename).
    """
    params = load_robot(source).params
    ratios = {
        "lower_leg": (result.alpha, params.lower_leg.length),
        "upper_leg": (result.beta, params.upper_leg.length),
        "body": (result.gamma, params.body.length),
    }
    text = source.read_text()
    seen: set[str] = set()

    def substitute(match: re.Match[str]) -> str:
        ratio, length = ratios[match["link"]]
        seen.add(match["link"])
        x = float(f"{ratio:.{digits}g}") * length
        return f"{match.group(1)}{x:.9g}{match.group(4)}"

    new = _INERTIAL_ORIGIN.sub(substitute, text)
    if seen != set(ratios):
        raise ConfigurationError(
            f"{source}: could not find the inertial origins of {sorted(set(ratios) - seen)}"
        )
    target = Path(target)
    # keep the permissions of the file replaced (mkstemp creates it owner-only)
    mode = (target if target.exists() else source).stat().st_mode & 0o777
    with atomic_path(target, mode) as tmp:
        tmp.write_text(new)
