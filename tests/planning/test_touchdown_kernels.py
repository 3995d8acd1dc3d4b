"""The touch-down pipeline's compiled kernels against their Python references.

Each kernel (``pinhop/native/src/touchdown.cpp``, wrapped by
:mod:`pinhop.planning.touchdown_kernels`) is compared with the Python code it replaces on
random states from a seeded generator. They agree to round-off, not bit for bit: the
kernels eliminate in their own order (a 9 x 9 and a 3 x 3 Gaussian elimination against
LAPACK's, the mass matrix from the chain's moments against Pinocchio's ``crba``). The
tolerances below are relative to each quantity's scale and sit about 100 times above the
largest differences measured on these states (noted at each), well below anything a
planner could see (the section 4.1 footholds move 1e-13 m).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from pinhop.errors import InfeasibleHopError
from pinhop.model.coordinates import q_to_paper, v_to_paper
from pinhop.model.robot import Robot
from pinhop.planning import touchdown_kernels
from pinhop.planning.impact import _newton_euler_system, impact_newton_euler
from pinhop.planning.polynomials import QuinticPolynomial
from pinhop.planning.stance import (
    CHECK_SAMPLES,
    StancePlan,
    _check_path_reference,
    foot_fixed_dynamics,
    foot_fixed_dynamics_pinocchio,
)
from pinhop.planning.touchdown import cog_x
from tests.native_support import require_kernels

STATES = 300


def _random_states(robot: Robot, seed: int, n: int = STATES):
    """Configurations within the joint limits (any foothold), velocities of a few rad/s."""
    rng = np.random.default_rng(seed)
    pin.seed(seed)
    for _ in range(n):
        q = pin.randomConfiguration(robot.model)
        q[0:2] = rng.uniform(-1.0, 1.0, 2)
        v = rng.normal(scale=3.0, size=robot.model.nv)
        yield q, v, rng


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1.0))


def test_impact_kernel_solves_the_newton_euler_system(robot: Robot) -> None:
    """The 9 unknowns to 1e-12 of their scale (measured 2e-14), energies to 1e-13 (1e-15)."""
    require_kernels()
    data = robot.create_data()
    worst = [0.0, 0.0]
    for q, v, _ in _random_states(robot, 1):
        a_mat, rhs = _newton_euler_system(robot.params, q_to_paper(q), v_to_paper(q, v))
        expected = np.linalg.solve(a_mat, rhs)
        compiled = touchdown_kernels.impact(robot, q, v)
        assert compiled is not None
        x, before, after = compiled
        worst[0] = max(worst[0], _relative(x, expected))
        v_plus = np.array([0.0, 0.0, x[2] - x[1] - x[0], x[0], x[1]])
        for energy, velocity in ((before, v), (after, v_plus)):
            reference = pin.computeKineticEnergy(robot.model, data, q, velocity)
            worst[1] = max(worst[1], abs(energy - reference) / max(reference, 1.0))
    assert worst[0] < 1e-12, f"unknowns differ by {worst[0]:.3g} of their scale"
    assert worst[1] < 1e-13, f"kinetic energies differ by {worst[1]:.3g} of their scale"


def test_impact_with_and_without_the_kernel(robot: Robot) -> None:
    """The public impact gives the same result either way (1e-12 of its scale)."""
    require_kernels()
    for q, v, _ in _random_states(robot, 2, 50):
        fast = impact_newton_euler(robot, q, v, require_compression=False)
        with touchdown_kernels.enabled(False):
            slow = impact_newton_euler(robot, q, v, require_compression=False)
        for name in ("v_plus", "P_F", "P_K", "P_H"):
            rel = _relative(getattr(fast, name), getattr(slow, name))
            assert rel < 1e-12, f"{name} differs by {rel:.3g}"
        assert fast.energy_lost == pytest.approx(slow.energy_lost, rel=1e-12, abs=1e-12)


def test_foot_fixed_kernel_matches_pinocchio(robot: Robot) -> None:
    """Accelerations and ground reaction to 1e-11 of their scale (measured 2e-13).

    With any foot velocity (a uniformly moving foot is an inertial frame: the joints move as
    on a fixed base, the root's origin does not accelerate), and any actuated torques.
    """
    require_kernels()
    worst = 0.0
    for q, v, rng in _random_states(robot, 3):
        tau = np.concatenate([[0.0, 0.0], rng.normal(scale=50.0, size=3)])
        compiled = touchdown_kernels.foot_fixed(robot, q, v, tau)
        assert compiled is not None
        a_ref, r_ref = foot_fixed_dynamics_pinocchio(robot, q, v, tau)
        worst = max(worst, _relative(compiled[0], a_ref), _relative(compiled[1], r_ref))
        np.testing.assert_array_equal(foot_fixed_dynamics(robot, q, v, tau)[0], compiled[0])
    assert worst < 1e-11, f"foot-fixed dynamics differ by {worst:.3g} of their scale"


def _other_robot(robot: Robot, change) -> Robot:
    model = pin.Model(robot.model)
    change(model)
    return dataclasses.replace(robot, model=model)


def _knee_placed_off_axis(model: pin.Model) -> None:
    placement = model.jointPlacements[2]
    model.jointPlacements[2] = pin.SE3(placement.rotation, placement.translation + [0, 0.01, 0])


def _gravity_tilted(model: pin.Model) -> None:
    model.gravity.linear = np.array([0.5, -9.79, 0.0])


@pytest.mark.parametrize("change", [_knee_placed_off_axis, _gravity_tilted])
def test_a_model_that_is_not_the_paper_chain_runs_pinocchio(robot: Robot, change) -> None:
    """A knee placed off the link axis, a tilted gravity: the kernel declines, Pinocchio runs."""
    require_kernels()
    other = _other_robot(robot, change)
    assert touchdown_kernels.paper_chain(robot)
    assert not touchdown_kernels.paper_chain(other)
    q, v, rng = next(_random_states(other, 4, 1))
    tau = np.concatenate([[0.0, 0.0], rng.normal(scale=50.0, size=3)])
    assert touchdown_kernels.foot_fixed(other, q, v, tau) is None
    a, r = foot_fixed_dynamics(other, q, v, tau)
    a_ref, r_ref = foot_fixed_dynamics_pinocchio(other, q, v, tau)
    np.testing.assert_array_equal(a, a_ref)
    np.testing.assert_array_equal(r, r_ref)
    # and the chain's answer would have been wrong for it (the check is not idle)
    a_chain, _ = touchdown_kernels.foot_fixed(robot, q, v, tau)
    assert _relative(a_chain, a_ref) > 1e-6


def _stance(robot: Robot, rng: np.random.Generator) -> StancePlan:
    """A random stance around the section 4.1 shape: some leave the limits or the ground."""
    duration = float(rng.uniform(0.1, 0.4))
    centres = (1.2, -1.3, 0.6)  # theta12, theta23, theta1 [rad]
    polys = []
    for centre in centres:
        c = rng.normal(scale=0.6, size=6)
        c[0] += centre
        polys.append(QuinticPolynomial(duration, tuple(float(x) for x in c)))
    nothing = (np.zeros(6), np.zeros(5), np.zeros(5))
    return StancePlan(duration, (0.0, 0.0), *polys, nothing, nothing, robot.params)


_KINDS = {1: "knee angle", 2: "hip angle", 3: "the knee goes", 4: "the hip goes"}


def test_stance_path_kernel_finds_the_faults_the_reference_finds(robot: Robot) -> None:
    """Same verdict and the same fault on 400 random stances (about half of them faulty)."""
    require_kernels()
    rng = np.random.default_rng(5)
    kinds = set()
    for _ in range(400):
        plan = _stance(robot, rng)
        polys = (plan.theta12, plan.theta23, plan.theta1)
        kind = touchdown_kernels.stance_path_fault(
            robot, tuple(p.coefficients for p in polys), plan.duration, CHECK_SAMPLES
        )
        try:
            _check_path_reference(robot, plan)
        except InfeasibleHopError as exc:
            assert kind in _KINDS, f"the reference raised ({exc}), the kernel found nothing"
            assert _KINDS[kind] in str(exc), f"kernel: {_KINDS[kind]!r}; reference: {exc}"
        else:
            assert kind == 0, f"the kernel found {_KINDS.get(kind)!r}, the reference nothing"
        kinds.add(kind)
    assert kinds == {0, 1, 2, 3, 4}, f"not every verdict was exercised: {sorted(kinds)}"


def test_switched_off_the_kernels_answer_none(robot: Robot) -> None:
    q, v, _ = next(_random_states(robot, 6, 1))
    with touchdown_kernels.enabled(False):
        assert not touchdown_kernels.available()
        assert touchdown_kernels.impact(robot, q, v) is None
        assert touchdown_kernels.foot_fixed(robot, q, v, np.zeros(5)) is None
        assert touchdown_kernels.stance_path_fault(robot, ((0.0,) * 6,) * 3, 1.0, 11) is None


def test_the_fused_kernel_gives_the_separate_kernels_bits(robot: Robot) -> None:
    """pk_touchdown = impact, then foot-fixed dynamics at v_plus, then eq. (28)'s X_G."""
    require_kernels()
    states = list(_random_states(robot, 7, 60))
    for (q, v, rng), (q_to, _, _) in zip(states[:30], states[30:], strict=True):
        tau = np.concatenate([[0.0, 0.0], rng.normal(scale=50.0, size=3)])
        fused = touchdown_kernels.touchdown(robot, q, v, tau, q_to)
        assert fused is not None
        x, before, after, a_plus, x_cog, x_cog_takeoff = fused
        assert (x, before, after) == touchdown_kernels.impact(robot, q, v)
        v_plus = np.array([0.0, 0.0, x[2] - x[1] - x[0], x[0], x[1]])
        separate = touchdown_kernels.foot_fixed(robot, q, v_plus, tau)
        np.testing.assert_array_equal(a_plus, separate[0])
        assert x_cog == cog_x(robot.params, q)
        assert x_cog_takeoff == cog_x(robot.params, q_to)


def test_a_gravity_changed_after_use_is_followed(robot: Robot) -> None:
    """The per-robot entry is rebuilt when model.gravity changes (the params follow it)."""
    require_kernels()
    other = _other_robot(robot, lambda model: None)
    q, v, rng = next(_random_states(other, 8, 1))
    tau = np.concatenate([[0.0, 0.0], rng.normal(scale=50.0, size=3)])
    for gravity in ((0.0, -9.81, 0.0), (0.0, -3.7, 0.0)):
        other.model.gravity.linear = np.array(gravity)
        compiled = touchdown_kernels.foot_fixed(other, q, v, tau)
        assert compiled is not None
        a_ref, _ = foot_fixed_dynamics_pinocchio(other, q, v, tau)
        assert _relative(compiled[0], a_ref) < 1e-11, gravity
    other.model.gravity.linear = np.array([0.3, -3.7, 0.0])
    assert touchdown_kernels.foot_fixed(other, q, v, tau) is None
