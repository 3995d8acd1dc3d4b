"""The effective inertia floor: the same numbers as its first, sample-by-sample form."""

import numpy as np
import pinocchio as pin

from pinhop.sim.inertia import effective_inertia_floor


def test_floor_equals_the_sample_by_sample_minimum(robot):
    model = robot.model
    data = model.createData()
    lower, upper = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    lower[:4], upper[:4] = -1.0, 1.0
    rng = np.random.default_rng(42)
    floor = np.full(model.nv, np.inf)
    for q in [pin.neutral(model)] + [
        pin.normalize(model, lower + (upper - lower) * rng.random(model.nq)) for _ in range(64)
    ]:
        m_inv = pin.computeMinverse(model, data, q)
        m_inv = np.triu(m_inv) + np.triu(m_inv, 1).T
        floor = np.minimum(floor, 1.0 / np.diag(m_inv))
    floor[:2] = 0.0
    assert np.array_equal(effective_inertia_floor(model), floor)
    # the Table I robot's (see the function's doc)
    np.testing.assert_allclose(floor[2:], [0.015, 0.011, 0.127], atol=6e-4)
