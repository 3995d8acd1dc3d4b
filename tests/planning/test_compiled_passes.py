"""The compiled flight planner (pinhop/native/src/planner*.cpp) against the Python passes.

The kernels do the Python's arithmetic operation for operation. The one product numpy hands
to BLAS in the passes (the quintics at the quadrature nodes) is summed as OpenBLAS's x86-64
FMA kernels sum it, so where numpy's BLAS does that (this machine) every pass equals the
Python's to the bit: :func:`test_the_passes_are_the_python_bits_where_blas_sums_in_order`.
The check grid's products are summed term by term (numpy's matrix-vector kernels order
theirs otherwise), so the foot's extremes agree to round-off. Elsewhere the tests allow
round-off: 1e-10 relative (absolute below 1), against a largest difference of 6e-12 (K12)
measured over 3,000 random plans with a term-by-term sum (the pull-up's quadratic amplifies
the rows' round-off where its roots are close; the secant's steps carry it on). Errors are
the same type; where an iteration diverges (angles of thousands of degrees, residuals of
radians) round-off can grow chaotically and change a message, so a few may differ.
"""

from __future__ import annotations

import ctypes
import math
from fractions import Fraction

import numpy as np
import pytest

from pinhop.errors import InfeasibleHopError, PinhopError
from pinhop.model.coordinates import Shape
from pinhop.model.robot import Robot
from pinhop.planning.flight import (
    PAPER_OBJECTIVE,
    PAPER_TAKEOFF,
    PAPER_TOUCHDOWN,
    Clearance,
    FlightPlan,
    FlightPlanner,
    FlightSettings,
    FootMotion,
    HopObjective,
    KickFactors,
)
from pinhop.planning.flight import compiled_passes as compiled_module
from pinhop.planning.flight.passes import iterate
from pinhop.planning.flight.planner import check_numbers
from tests.native_support import require_kernels

#: Relative agreement (absolute below 1) of every number of a plan; see the module doc.
TOLERANCE = 1e-10

_NUMBERS = (
    "T_fl", "Ydot_G_to", "hop_height", "mu_G", "theta3dot_td", "K12", "K23", "t_star",
    "theta3_touchdown_real", "residual", "foot_apex", "foot_apex_time", "foot_min",
    "foot_min_time",
)


@pytest.fixture(scope="module")
def planners(robot: Robot) -> tuple[FlightPlanner, FlightPlanner]:
    """(the Python planner, the compiled one) of the paper's robot."""
    require_kernels()
    compiled = FlightPlanner(robot)
    assert compiled.compiled, "the kernels library is built but the planner does not use it"
    return FlightPlanner(robot, compiled=False), compiled


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= TOLERANCE * max(1.0, abs(a))


def assert_plans_agree(python: FlightPlan, compiled: FlightPlan, label: str) -> None:
    """Every number of the two plans within TOLERANCE, the same passes and history length."""
    assert python.passes == compiled.passes, label
    assert python.converged == compiled.converged, label
    for name in _NUMBERS:
        a, b = getattr(python, name), getattr(compiled, name)
        assert _close(a, b), f"{label}: {name} {a!r} (Python) vs {b!r} (compiled)"
    for poly in ("theta12_polynomial", "theta23_polynomial"):
        a = getattr(python, poly).coefficients
        b = getattr(compiled, poly).coefficients
        assert all(map(_close, a, b)), f"{label}: {poly} {a} vs {b}"
    for p, c in zip(python.history, compiled.history, strict=True):
        assert all(map(_close, p, c)), f"{label}: history {p} vs {c}"


def _outcome(planner: FlightPlanner, case: dict) -> FlightPlan | PinhopError:
    try:
        return planner.plan(**case)
    except PinhopError as exc:
        return exc


SETTINGS = {
    "secant": None,
    "paper n=2": FlightSettings(update="paper", max_passes=2),
    "paper to 1e-6": FlightSettings(update="paper", max_passes=50),
    "previous zeta3*": FlightSettings(zeta3_star="previous"),
}


@pytest.mark.parametrize("name", list(SETTINGS))
def test_section_4_1_and_4_2_plans_agree(planners, name: str) -> None:
    python, compiled = planners
    settings = SETTINGS[name]
    objectives = {
        "4.1": PAPER_OBJECTIVE,
        "4.2 (+20 %)": HopObjective(1.2, 0.48, 0.0),
        "step down": HopObjective(1.0, 0.4, -0.02),
    }
    for label, objective in objectives.items():
        for clearance in (None, Clearance(0.05, "apex"), Clearance(0.06, 0.45)):
            case = dict(objective=objective, takeoff=PAPER_TAKEOFF, touchdown=PAPER_TOUCHDOWN,
                        clearance=clearance, settings=settings, takeoff_foot=(0.3, 0.0))
            assert_plans_agree(python.plan(**case), compiled.plan(**case),
                               f"{label}, {name}, {clearance}")


def _random_case(rng: np.random.Generator, spread: float, passes: tuple = (None, 2, 5, 30)) -> dict:
    """A random plan request; ``spread`` scales how far it strays from section 4.1's."""
    def shape(base: Shape) -> Shape:
        return Shape(*(v + spread * rng.uniform(-0.3, 0.3) for v in
                       (base.theta12, base.theta23, base.theta3)))

    kind = rng.integers(3)
    motion = (None if kind == 0 else FootMotion(*rng.uniform((-2, -1, -5, -30), (0, 1, 5, 0)))
              if kind == 1 else KickFactors(*rng.uniform((-2, -0.5, -1, 0), (0, 0.5, 1, 3))))
    return dict(
        objective=HopObjective(
            float(rng.uniform(1 - 0.4 * spread, 1 + 2 * spread)),
            float(rng.uniform(0.4 - 0.3 * spread, 0.4 + 0.5 * spread)),
            float(spread * rng.uniform(-0.15, 0.15)),
        ),
        takeoff=shape(PAPER_TAKEOFF),
        touchdown=shape(PAPER_TOUCHDOWN),
        foot_motion=motion,
        clearance=Clearance(float(rng.uniform(0.0, 0.2 * spread)),
                            (None, "apex", float(rng.uniform(0.2, 0.8)))[rng.integers(3)]),
        settings=FlightSettings(
            update=("secant", "paper")[rng.integers(2)],
            max_passes=passes[rng.integers(len(passes))],
            zeta3_star=("approx", "previous")[rng.integers(2)],
            ground_tolerance=float(rng.uniform(0.0, 0.05)),
        ),
        takeoff_foot=(float(rng.uniform(-1, 1)), float(rng.uniform(-0.1, 0.1))),
    )


def test_random_plans_agree_and_fail_alike(planners) -> None:
    """Near section 4.1: the same plans, errors of the same type, nearly all word for word.

    A message may differ where the plan diverged (a secant iteration left with a residual
    of radians, a paper update whose knee spans thousands of degrees): there the kernel's
    round-off grows like the plan. At most 2 % of the errors may differ, each of the same type.
    """
    python, compiled = planners
    rng = np.random.default_rng(20261218)
    outcomes = {"plan": 0, "error": 0}
    worded_apart = []
    for i in range(300):
        case = _random_case(rng, 0.5, (None, 2, 4))
        a, b = _outcome(python, case), _outcome(compiled, case)
        if isinstance(a, PinhopError) or isinstance(b, PinhopError):
            assert type(a) is type(b), f"case {i}: {a!r} vs {b!r}"
            outcomes["error"] += 1
            if str(a) != str(b):
                worded_apart.append((i, str(a), str(b)))
        else:
            assert_plans_agree(a, b, f"case {i}")
            outcomes["plan"] += 1
    assert min(outcomes.values()) > 50, outcomes  # both kinds well represented
    assert len(worded_apart) <= 0.02 * outcomes["error"], worded_apart


def test_far_off_requests_fail_with_the_same_type(planners) -> None:
    """Far from any sensible hop (ill-conditioned, diverging): the same outcome type."""
    python, compiled = planners
    rng = np.random.default_rng(7)
    for i in range(300):
        case = _random_case(rng, 2.0)
        a, b = _outcome(python, case), _outcome(compiled, case)
        assert type(a) is type(b), f"case {i}: {a!r} vs {b!r}"
        if isinstance(a, FlightPlan):
            assert_plans_agree(a, b, f"case {i}")


def _paper_problem(planner: FlightPlanner):
    """The paper plan's FlightProblem and first rate, as the planner hands them on."""
    seen = {}
    original = compiled_module.CompiledPasses.plan

    def grab(self, flight, settings, w, cog, python):
        seen.update(flight=flight, w=w, cog=cog)
        return original(self, flight, settings, w, cog, python)

    compiled_module.CompiledPasses.plan = grab
    try:
        planner.plan(PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN)
    finally:
        compiled_module.CompiledPasses.plan = original
    return seen["flight"], seen["w"], seen["cog"]


def test_each_kernel_against_its_python_function(planners, robot: Robot) -> None:
    """pk_flight_iterate against iterate, pk_flight_check against check_numbers."""
    python, compiled = planners
    flight, w, cog = _paper_problem(compiled)
    passes = compiled._compiled
    rng = np.random.default_rng(3)
    levers = np.array([robot.params.cog_lever_a, robot.params.cog_lever_b,
                       robot.params.cog_lever_c])
    for _ in range(50):
        secant = bool(rng.integers(2))
        settings = FlightSettings(update="secant" if secant else "paper",
                                  max_passes=None if secant else 4,
                                  zeta3_star=("approx", "previous")[rng.integers(2)])
        start = w + float(rng.uniform(-0.5, 0.5))
        (ref, ref_history), (got, got_history) = (
            iterate(flight, settings, start), passes.iterate(flight, settings, start)
        )
        for field in ("w", "mu", "residual", "theta3_real"):
            assert _close(getattr(ref, field), getattr(got, field)), field
        assert all(map(_close, ref.integrand, got.integrand))
        assert all(map(_close, ref.gains, got.gains))
        assert len(ref_history) == len(got_history)
        _, _, numbers = passes.plan(flight, settings, start, cog, python._plan_python)
        assert all(map(_close, check_numbers(flight, got, levers, cog), numbers))


def _blas_sums_in_order() -> bool:
    """Whether numpy's small matrix product is the in-order FMA chain the kernel forms."""
    from pinhop.planning.flight.grids import HALF_PROFILE

    rng = np.random.default_rng(5)
    coefficients = rng.normal(size=(2, 6)).tolist()
    evaluation = HALF_PROFILE.evaluation
    rows = (np.array(coefficients) @ evaluation).tolist()

    def fma(x: float, y: float, z: float) -> float:  # exact, then rounded once (as math.fma)
        return float(Fraction(x) * Fraction(y) + Fraction(z))

    for row, c in zip(rows, coefficients, strict=True):
        for j, column in enumerate(evaluation.T.tolist()):
            acc = c[0] * column[0]
            for k in range(1, 6):
                acc = fma(c[k], column[k], acc)
            if acc != row[j]:
                return False
    return True


def test_the_passes_are_the_python_bits_where_blas_sums_in_order(planners) -> None:
    """Section 4.1's plans: every number of the passes equal (the check's to round-off)."""
    if not _blas_sums_in_order():
        pytest.skip("numpy's BLAS sums the small product in another order")
    python, compiled = planners
    for settings in SETTINGS.values():
        a = python.plan(PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN, settings=settings)
        b = compiled.plan(PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN, settings=settings)
        for name in ("mu_G", "theta3dot_td", "K12", "K23", "theta3_touchdown_real", "residual"):
            assert getattr(a, name) == getattr(b, name), name
        assert a.history == b.history
        assert a.theta12_polynomial.coefficients == b.theta12_polynomial.coefficients
        assert a.theta23_polynomial.coefficients == b.theta23_polynomial.coefficients


def test_eq16_is_the_python_arithmetic_to_the_bit(robot: Robot) -> None:
    """pk_theta3_rate against analytic.theta3_rates: same operations, same libm, same bits."""
    require_kernels()
    import pinhop.native
    from pinhop.model import analytic
    from pinhop.planning.flight.passes import quadrature_constants

    lib = pinhop.native.kernels()
    fn = lib.pk_theta3_rate
    fn.restype = ctypes.c_double
    fn.argtypes = (ctypes.c_void_p, *(ctypes.c_double,) * 5)
    k = analytic.momentum_constants(robot.params)
    quad = (ctypes.c_double * 6)(*quadrature_constants(k))
    rng = np.random.default_rng(11)
    states = rng.uniform((-3, -3, -20, -20, -2), (3, 3, 20, 20, 2), (2000, 5)).tolist()
    for z12, z23, r12, r23, mu_t in states:
        (ref,) = analytic.theta3_rates(k, mu_t, (z12,), (z23,), (r12,), (r23,))
        assert fn(quad, mu_t, z12, z23, r12, r23) == ref


def test_a_python_domain_error_runs_the_python_passes(planners) -> None:
    """Where Python raises math's ValueError (sin of inf) the kernel defers to Python."""
    _, compiled = planners
    flight, w, _ = _paper_problem(compiled)
    shapes = list(flight.shapes)
    shapes[2] = math.inf  # theta3 at take-off: zeta3* = inf, sin(zeta3*) in eq. (26)
    broken = flight._replace(shapes=tuple(shapes))
    passes = compiled._compiled
    with pytest.raises(ValueError, match="math domain error"):
        iterate(broken, FlightSettings(), w)
    with pytest.raises(ValueError, match="math domain error"):
        passes.iterate(broken, FlightSettings(), w)
    passes._pack(broken, FlightSettings(), w, (0.0, 0.0, 0.0))
    problem, sizes, out = passes._addresses
    code = passes._iterate_fn(problem, passes._packed(broken.profile)[2], sizes, out)
    assert code == compiled_module._FALLBACK


def test_typed_errors_come_from_the_kernel(planners) -> None:
    """The pull-up's and the iteration's failures, raised from the kernel's codes."""
    python, compiled = planners
    cases = {
        "no root": dict(clearance=Clearance(0.6)),
        "not converged": dict(settings=FlightSettings(max_passes=1)),
    }
    for name, extra in cases.items():
        case = dict(objective=PAPER_OBJECTIVE, takeoff=PAPER_TAKEOFF, touchdown=PAPER_TOUCHDOWN,
                    **extra)
        with pytest.raises(InfeasibleHopError) as ref:
            python.plan(**case)
        with pytest.raises(InfeasibleHopError) as got:
            compiled.plan(**case)
        assert str(ref.value) == str(got.value), name


def test_the_switch_and_a_missing_library_give_the_python_planner(monkeypatch, robot) -> None:
    require_kernels()
    monkeypatch.setenv("PINHOP_KERNELS", "0")
    assert not FlightPlanner(robot).compiled
    monkeypatch.delenv("PINHOP_KERNELS")
    assert FlightPlanner(robot).compiled
    assert not FlightPlanner(robot, compiled=False).compiled


def test_the_kernel_checks_its_layout(robot) -> None:
    """A library with another problem layout is refused (the planner then runs Python)."""
    require_kernels()

    class Stale:
        def __init__(self, lib: ctypes.CDLL) -> None:
            self.pk_flight_iterate = lib.pk_flight_iterate
            self.pk_flight_plan = lib.pk_flight_plan
            self.pk_flight_problem_size = ctypes.CFUNCTYPE(ctypes.c_int64)(lambda: 69)

    import pinhop.native

    with pytest.raises(ImportError, match="layout"):
        compiled_module.CompiledPasses(Stale(pinhop.native.kernels()))
