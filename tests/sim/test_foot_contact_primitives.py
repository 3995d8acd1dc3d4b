"""The toe/heel contact's primitives: the compiled step against the oracle, and the pivot's
linearisation against finite differences.

The sole's support (which surface carries it, how much of it) and the pivoting foot's
force and linearisation of src/pivot.h are compared with tests/sim/oracle on random
states over a terrain with a gap, a step up, a step down and slopes (relative 1e-12, as
tests/sim/test_oracle_primitives.py: both do the same arithmetic in the same order).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from oracle.ground import GroundModel
from oracle.pivot import Pivot, dragged_pivot, pivot_force, pivot_linearize

from pinhop.sim import native
from pinhop.sim.backends.compiled import CompiledBackend
from pinhop.sim.ground import GroundParameters
from pinhop.sim.simulator import Simulator
from pinhop.sim.surfaces import Surface, SurfaceTerrain
from pinhop.sim.terrain import SOLE_REACH, sole_support

pytestmark = pytest.mark.usefixtures("native_or_skip")

#: A stone, a gap, a stone with a step up, a 10 % slope, a step down, a kink.
TERRAIN = SurfaceTerrain([
    Surface(-0.6, 0.0, 0.0, 0.0, "a"),
    Surface(0.12, 0.3, 0.0, 0.0, "b"),
    Surface(0.3, 0.5, 0.03, 0.05, "slope"),
    Surface(0.5, 0.7, 0.01, 0.01, "down"),
    Surface(0.7, 0.9, 0.01, 0.04, "kink"),
])


def _compiled(robot):
    sim = Simulator(robot, terrain=TERRAIN)
    settings = sim.settings()
    model, floor = CompiledBackend().model(settings)
    return sim, native.NativeRun(model, CompiledBackend.config(settings, floor))


def test_the_sole_support_agrees_with_the_oracle(robot):
    _, run = _compiled(robot)
    toe, heel = robot.params.toe_length, robot.params.heel_length
    rng = np.random.default_rng(7)
    xs = np.concatenate([rng.uniform(-0.7, 1.0, 400), [0.0, 0.12, 0.3, 0.5, 0.7, 0.05, 0.15]])
    for x in xs:
        for stance in (False, True):
            y = TERRAIN.height(x) + rng.uniform(-0.06, 0.01)
            want = sole_support(TERRAIN, x, toe, heel, y, SOLE_REACH if stance else 0.0)
            got = run.ground_support(x, y, stance)
            np.testing.assert_allclose(got, [want.height, want.slope, want.behind, want.ahead],
                                       rtol=1e-12, atol=1e-15, err_msg=f"x = {x}, y = {y}")


def _random_pivot(rng):
    px, py = rng.uniform(-0.3, 0.3), rng.uniform(-0.05, 0.05)
    angle = rng.uniform(-math.pi, math.pi)
    length = rng.uniform(0.02, 0.15)
    foot = np.array([px + length * math.cos(angle), py + length * math.sin(angle)])
    foot += rng.normal(scale=2e-4, size=2)
    slope = rng.choice([0.0, 0.1763, -0.05])
    norm = math.hypot(1.0, slope)
    pivot = Pivot(np.array([px, py]), (-slope / norm, 1.0 / norm), length, angle,
                  rng.choice([-1.0, 1.0]), rng.normal(scale=20.0))
    return foot, rng.normal(scale=0.5, size=2), pivot


def _pivot_vector(p):
    return np.array([*p.point, p.length, p.tau, *p.normal])


def test_the_pivot_force_and_linearisation_agree_with_the_oracle(robot):
    sim, run = _compiled(robot)
    params = sim.ground
    rng = np.random.default_rng(8)
    for _ in range(300):
        foot, velocity, pivot = _random_pivot(rng)
        c = pivot_force(params, pivot, foot, velocity)
        lin = pivot_linearize(params, c)
        want = np.array([*c.force, c.normal, c.tangential, c.penetration, c.normal_trial,
                         c.tangential_trial, float(c.sliding), *c.frame, *lin.force,
                         *lin.stiffness.ravel(), *lin.damping.ravel()])
        got = run.pivot_force(foot, velocity, _pivot_vector(pivot))
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)


def test_the_pivot_linearisation_is_the_force_derivative(robot):
    # -dF/dp and -dF/du by central differences (the torque held), pushing or slack
    params = Simulator(robot).ground
    rng = np.random.default_rng(9)
    seen = set()
    for _ in range(200):
        foot, velocity, pivot = _random_pivot(rng)
        c = pivot_force(params, pivot, foot, velocity)
        lin = pivot_linearize(params, c)
        h = 1e-8
        for j in range(2):
            dp = np.zeros(2)
            dp[j] = h
            f_plus = pivot_force(params, pivot, foot + dp, velocity).force
            f_minus = pivot_force(params, pivot, foot - dp, velocity).force
            u_plus = pivot_force(params, pivot, foot, velocity + dp).force
            u_minus = pivot_force(params, pivot, foot, velocity - dp).force
            if (pivot_force(params, pivot, foot + dp, velocity).pushing != c.pushing
                    or pivot_force(params, pivot, foot - dp, velocity).pushing != c.pushing):
                continue  # across the kink of max(0, .)
            scale = 1e-6 * (params.stiffness + abs(c.tau) / c.length**2 + 1.0)
            np.testing.assert_allclose(-(f_plus - f_minus) / (2 * h), lin.stiffness[:, j],
                                       rtol=1e-5, atol=scale)
            np.testing.assert_allclose(-(u_plus - u_minus) / (2 * h), lin.damping[:, j],
                                       rtol=1e-5, atol=1e-6 * params.damping)
        seen.add(c.pushing)
    assert seen == {True, False}


def test_the_flat_ground_force_is_measured_from_the_carrying_surface(robot):
    # the ankle over the gap, the heel on stone a: the penetration is stone a's
    ground = GroundModel(Simulator(robot).ground, TERRAIN)
    ground.stance = True
    foot = np.array([0.02, -1e-4])
    c = ground.force(foot, np.zeros(2), foot)
    assert c.penetration == pytest.approx(1e-4, rel=1e-9)
    assert c.normal == pytest.approx(1e6 * 1e-4, rel=1e-9)
    # the gap's floor would have given none
    assert TERRAIN.height(0.02) < -0.4


def test_a_pivot_outside_the_friction_cone_is_dragged_back_onto_it(robot):
    params = GroundParameters(friction=0.3).for_mass(robot.params.total_mass)
    rng = np.random.default_rng(10)
    dragged = held = close = edge = 0
    for _ in range(400):
        foot, velocity, pivot = _random_pivot(rng)
        velocity *= 0.05  # a foot turning slowly (its strut's damping moves with P too)
        c = pivot_force(params, pivot, foot, velocity)
        moved = dragged_pivot(params, pivot, c)
        inside = c.normal > 0.0 and abs(c.tangential) <= 0.3 * c.normal
        if moved is None:
            held += inside
            continue
        assert not inside
        dragged += 1
        point, d = moved
        nx, ny = pivot.normal
        # along the surface line through P, by d
        np.testing.assert_allclose(point - pivot.point, [d * ny, -d * nx], rtol=0, atol=1e-15)
        after = pivot_force(params, Pivot(point, pivot.normal, pivot.length, pivot.angle,
                                          pivot.turn, pivot.tau), foot, velocity)
        # the strut sheds axial force: the force comes back onto the cone's edge (to first
        # order: e, L and the strut's damping move with P), or, where the cross force -tau/L
        # alone leaves the cone, the axial force is shed entirely
        before = abs(c.tangential) - 0.3 * c.normal
        excess = abs(after.tangential) - 0.3 * after.normal
        assert after.normal_trial < c.normal_trial
        shed = after.normal_trial < 0.05 * c.normal_trial
        assert excess < 0.5 * before or shed, (excess, before)
        if not shed:
            edge += 1
            close += abs(excess) < 0.01 * np.hypot(*after.force)
    assert dragged > 20 and held > 20 and edge > 10 and close >= 0.9 * edge, (edge, close)
