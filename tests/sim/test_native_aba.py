"""The compiled step's trimmed ABA is Pinocchio's, bit for bit."""

import numpy as np
import pinocchio as pin

from pinhop.sim import native
from pinhop.sim.backends.compiled import CompiledBackend
from pinhop.sim.simulator import Simulator


def test_step_aba_equals_pinocchios_aba_compiled_alike(robot):
    sim = Simulator(robot)
    compiled, floor = CompiledBackend().model(sim.settings())
    run = native.NativeRun(compiled, CompiledBackend.config(sim.settings(), floor))
    rng = np.random.default_rng(11)
    for i in range(300):
        q = pin.randomConfiguration(robot.model, -3.0 * np.ones(6), 3.0 * np.ones(6))
        v, tau = 5.0 * rng.normal(size=5), 50.0 * rng.normal(size=5)
        armature = rng.uniform(0.0, 1.0, 5) if i % 2 else np.zeros(5)
        want = run.aba(q, v, tau, armature, reference=True)
        # the same operations in the same order, one compilation: equal, not just close
        assert np.array_equal(run.aba(q, v, tau, armature), want), i
        # and Pinocchio's own ABA (another compilation of it) to round-off
        m = pin.Model(robot.model)
        m.armature = armature
        np.testing.assert_allclose(want, pin.aba(m, m.createData(), q, v, tau), atol=1e-9)
