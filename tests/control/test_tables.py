"""The compiled reference tables against their Python reference, and the fallback.

Tolerance: 1e-12 of each column's largest magnitude (absolute 1e-12 m for the landing dip).
The kernels do the Python reference's arithmetic operation for operation except three sums
numpy does in matrix products (the quintics in their power basis, the 3-node rule of each
grid piece): those differ in the last bit, theta3 accumulates ~300 of them (~1e-14 rad) and
the inverse dynamics' cancellations lift a torque's error to ~1e-13 of its column. 1e-12
leaves a margin of 10 and still catches any wrong term (a single changed operand moves a
column by far more).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from native_support import require_kernels, require_native

from pinhop.control import tables
from pinhop.errors import ConfigurationError, InfeasibleHopError
from pinhop.experiments.paper import run_experiment, steady_state_config, transition_config
from pinhop.model.robot import LinkParameters, Robot, RobotParameters, load_robot
from pinhop.native import tables as native
from pinhop.planning.flight import (
    PAPER_OBJECTIVE,
    PAPER_TAKEOFF,
    PAPER_TOUCHDOWN,
    FlightPlan,
    plan_flight,
)
from pinhop.planning.flight.compiled import foot_heights as compiled_heights
from pinhop.planning.polynomials import QuinticPolynomial
from pinhop.planning.stance import StancePlan

RTOL = 1e-12
STEP = 2e-3  # the controller's default reference step [s]


@pytest.fixture
def _kernels() -> None:
    require_kernels()  # skips when the kernels are not built (fails in CI)
    assert native.available()


compiled = pytest.mark.usefixtures("_kernels")


def _close(got: np.ndarray, want: np.ndarray, what: str) -> None:
    scale = np.maximum(np.abs(want).max(axis=0), 1e-300)
    error = (np.abs(got - want) / scale).max()
    assert error <= RTOL, f"{what}: relative error {error:.3g} > {RTOL:g}"


def _same_table(got: tables.ReferenceTable, want: tables.ReferenceTable, what: str) -> None:
    assert got.duration == want.duration and got.step == want.step, what
    assert got.rows.shape == want.rows.shape, what
    for name in ("q_ref", "v_ref", "tau_ff"):
        _close(getattr(got, name), getattr(want, name), f"{what} {name}")
    # the tangents are step * v, computed the same way from the same v
    _close(got.rows[:, 3:6], want.rows[:, 3:6], f"{what} tangents")


@pytest.fixture(scope="module")
def robot() -> Robot:
    return load_robot()


@pytest.fixture(scope="module")
def paper_plans(robot: Robot) -> list[FlightPlan]:
    """Section 4.1's first two flights and section 4.2's faster, longer second flight."""
    first = plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN)
    q_td = first.touchdown_state_q_v_a()[0]
    foot = (float(q_td[0]), float(q_td[1]))
    second = plan_flight(robot, PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
                         takeoff_foot=foot)
    faster = dataclasses.replace(PAPER_OBJECTIVE, velocity=1.2, step_length=0.48)
    changed = plan_flight(robot, faster, PAPER_TAKEOFF, PAPER_TOUCHDOWN, takeoff_foot=foot)
    return [first, second, changed]


def _random_plans(robot: Robot, base: FlightPlan, count: int, seed: int) -> list[FlightPlan]:
    """Planned flights to random objectives, and ``base`` with random coefficients.

    The table only evaluates a plan's formulas, so plans whose fields do not belong
    together (random quintics, gains, t*, mu_G, COG) exercise every term as well.
    """
    rng = np.random.default_rng(seed)
    out: list[FlightPlan] = []
    while len(out) < count // 2:
        objective = dataclasses.replace(
            PAPER_OBJECTIVE, velocity=float(rng.uniform(0.6, 1.4)),
            step_length=float(rng.uniform(0.25, 0.5)),
            step_height=float(rng.uniform(-0.03, 0.03)),
        )
        try:
            out.append(plan_flight(robot, objective, PAPER_TAKEOFF, PAPER_TOUCHDOWN,
                                   takeoff_foot=(float(rng.uniform(-1, 1)), 0.0)))
        except InfeasibleHopError:
            continue
    for _ in range(count - len(out)):
        T = float(rng.uniform(0.15, 0.6))
        quintics = [QuinticPolynomial(T, tuple(rng.normal(0.0, 0.5, 6))) for _ in range(2)]
        out.append(dataclasses.replace(
            base, T_fl=T, t_star=float(rng.uniform(0.2, 0.8)) * T,
            theta12_polynomial=quintics[0], theta23_polynomial=quintics[1],
            K12=float(rng.normal(0.0, 0.3)), K23=float(rng.normal(0.0, 0.3)),
            mu_G=float(rng.normal(0.0, 2.0)), Ydot_G_to=float(rng.uniform(0.5, 2.0)),
            cog_takeoff=(float(rng.normal()), float(rng.uniform(0.5, 1.0))),
        ))
    return out


def _other_params(params: RobotParameters, seed: int) -> RobotParameters:
    """``params`` with every link's numbers and gravity scaled at random by up to 20 %."""
    rng = np.random.default_rng(seed)

    def link(x: LinkParameters) -> LinkParameters:
        s = rng.uniform(0.8, 1.2, 4)
        return dataclasses.replace(x, length=x.length * s[0], mass=x.mass * s[1],
                                   inertia=x.inertia * s[2], com_ratio=x.com_ratio * s[3])

    return dataclasses.replace(params, lower_leg=link(params.lower_leg),
                               upper_leg=link(params.upper_leg), body=link(params.body),
                               gravity=params.gravity * float(rng.uniform(0.8, 1.2)))


@compiled
@pytest.mark.parametrize("feedforward", [True, False])
def test_flight_tables_of_the_paper_plans(robot: Robot, paper_plans, feedforward) -> None:
    for k, plan in enumerate(paper_plans):
        got, dip = tables.flight_table(robot.params, plan, STEP, feedforward)
        want, want_dip = tables.flight_table_python(robot.params, plan, STEP, feedforward)
        _same_table(got, want, f"plan {k}")
        assert abs(dip - want_dip) <= 1e-12, (k, dip, want_dip)
        if not feedforward:
            assert not got.tau_ff.any()


@compiled
def test_flight_tables_of_random_plans(robot: Robot, paper_plans) -> None:
    plans = _random_plans(robot, paper_plans[0], 24, seed=3)
    for k, plan in enumerate(plans):
        # the inverse dynamics on other parameters than the plan's (a body-mass estimate)
        params = robot.params if k % 2 else _other_params(robot.params, k)
        step = (STEP, 1e-3, 7.3e-3)[k % 3]
        got, dip = tables.flight_table(params, plan, step, True)
        want, want_dip = tables.flight_table_python(params, plan, step, True)
        _same_table(got, want, f"random plan {k}")
        assert abs(dip - want_dip) <= 1e-12 * max(1.0, abs(want_dip)), (k, dip, want_dip)


def _random_stance(params: RobotParameters, rng: np.random.Generator) -> StancePlan:
    T = float(rng.uniform(0.05, 0.3))
    polys = [QuinticPolynomial(T, tuple(rng.normal(0.0, 0.5, 6))) for _ in range(3)]
    state = (np.zeros(6), np.zeros(5), np.zeros(5))
    return StancePlan(T, (0.0, 0.0), polys[0], polys[1], polys[2], state, state, params)


@compiled
def test_stance_tables_of_random_plans(robot: Robot) -> None:
    rng = np.random.default_rng(5)
    for k in range(30):
        plan = _random_stance(robot.params, rng)
        params = robot.params if k % 2 else _other_params(robot.params, 100 + k)
        step = (STEP, 1e-3, 7.3e-3)[k % 3]
        got = tables.stance_table(params, plan, step, k % 5 != 0)
        want = tables.stance_table_python(params, plan, step, k % 5 != 0)
        _same_table(got, want, f"stance {k}")


def test_the_fallback_is_the_python_reference(robot: Robot, paper_plans, monkeypatch) -> None:
    """Without the library the tables are the Python ones, to the bit."""
    monkeypatch.setenv("PINHOP_KERNELS", "0")  # the documented switch to the Python paths
    assert not native.available()
    plan = paper_plans[1]
    got, dip = tables.flight_table(robot.params, plan, STEP, True)
    want, want_dip = tables.flight_table_python(robot.params, plan, STEP, True)
    assert np.array_equal(got.rows, want.rows) and dip == want_dip
    stance = _random_stance(robot.params, np.random.default_rng(1))
    assert np.array_equal(tables.stance_table(robot.params, stance, STEP, True).rows,
                          tables.stance_table_python(robot.params, stance, STEP, True).rows)


def test_the_grid_is_the_python_grid() -> None:
    for duration, step in ((0.41, 2e-3), (0.2, 0.02), (0.0123, 1e-3), (1e-4, 2e-3)):
        times, spacing = tables.reference_grid(duration, step)
        n = max(math.ceil(duration / step), 2) + 1
        assert times.size == n and times[-1] == duration and spacing == duration / (n - 1)


@compiled
def test_a_bad_grid_is_refused() -> None:
    with pytest.raises(ValueError, match="n >= 2"):
        native.stance_rows(np.zeros(native.ROBOT_SIZE), np.zeros(native.STANCE_SIZE), 1.0, 1,
                           True)


def _footholds(robot: Robot, config, monkeypatch, use_compiled: bool) -> np.ndarray:
    with monkeypatch.context() as patch:
        if not use_compiled:
            patch.setenv("PINHOP_KERNELS", "0")
        result = run_experiment(config, robot, progress=False)
    assert result.ok, result.simulation.failure
    return np.array([r.foothold for r in result.records])


@compiled
@pytest.mark.parametrize("section", ["4.1", "4.2"])
def test_the_paper_footholds_do_not_move(robot: Robot, monkeypatch, section: str) -> None:
    """Sections 4.1 (20 hops) and 4.2 (8 hops) closed loop: compiled tables against Python."""
    require_native()
    config = steady_state_config(20) if section == "4.1" else transition_config(8, 1.2)
    got = _footholds(robot, config, monkeypatch, True)
    want = _footholds(robot, config, monkeypatch, False)
    assert got.shape == want.shape
    assert np.abs(got - want).max() <= 1e-9


@compiled
def test_takeoff_states_are_the_python_ones_to_the_bit(robot: Robot, paper_plans,
                                                        monkeypatch) -> None:
    """FlightPlan.takeoff_state_q_v_a through the kernel: at t = 0 the same arithmetic."""
    plans = paper_plans + _random_plans(robot, paper_plans[0], 30, seed=11)
    got = [plan.takeoff_state_q_v_a() for plan in plans]
    monkeypatch.setenv("PINHOP_KERNELS", "0")
    for k, plan in enumerate(plans):
        want = plan.takeoff_state_q_v_a()
        for a, b, name in zip(got[k], want, "qva", strict=True):
            assert np.array_equal(a, b), (k, name, a - b)


@compiled
def test_landing_heights_are_the_sampled_ones(robot: Robot, paper_plans) -> None:
    """The landing dip's foot heights (last quarter, 64 points): to 1e-12 m (round-off:
    theta3 at the first point by the 24-node rule summed in another order than numpy's)."""
    plans = paper_plans + _random_plans(robot, paper_plans[0], 20, seed=13)
    for k, plan in enumerate(plans):
        got = tables.landing_heights(plan)
        times = np.linspace(0.75 * plan.T_fl, plan.T_fl, 64)
        want = plan.sample_grid(times, orders=(), foot=(0,)).foot[0][1]
        assert got.shape == want.shape
        assert np.abs(got - want).max() <= 1e-12 * max(1.0, np.abs(want).max()), k
    with pytest.raises(ValueError, match="n >= 2"):
        compiled_heights(paper_plans[0], 0.0, 1)


def test_a_table_of_rows_is_the_table_and_checks_them() -> None:
    rng = np.random.default_rng(2)
    q, v, tau = (rng.normal(size=(5, 3)) for _ in range(3))
    want = tables.ReferenceTable(0.4, 0.1, q, v, tau)
    got = tables.ReferenceTable.of_rows(0.4, 0.1, np.array(want.rows))
    assert np.array_equal(got.rows, want.rows) and not got.rows.flags.writeable
    for t in (0.0, 0.13, 0.4, 0.5):
        assert all(np.array_equal(a, b) for a, b in zip(got.at(t), want.at(t), strict=True))
    rows = np.array(want.rows)
    rows[2, 10] = np.nan
    with pytest.raises(ConfigurationError, match="finite"):
        tables.ReferenceTable.of_rows(0.4, 0.1, rows)
