import numpy as np
import pinocchio as pin
import pytest
from simhelpers import ConstantController, posture_controller, standing_configuration

from pinhop.control.interface import JointCommand
from pinhop.errors import SimulationError
from pinhop.sim.log import TOUCHDOWN, SimulationLog
from pinhop.sim.simulator import Simulator


@pytest.fixture(scope="module")
def drop_log(robot):
    q0 = standing_configuration(robot, height=0.03)
    v0 = np.array([0.2, 0.1, 0.3, -0.5, 0.4])
    return Simulator(robot).run(posture_controller(robot, q0), q0, v0, 0.3).log


def test_log_quantities_agree_with_pinocchio(robot, drop_log):
    model, data = robot.model, robot.model.createData()
    for i in np.random.default_rng(42).integers(0, len(drop_log), 10):
        q, v = drop_log.q[i], drop_log.v[i]
        pin.centerOfMass(model, data, q, v)
        h = pin.computeCentroidalMomentum(model, data, q, v)
        # the log's COG and momentum come from eqs. (1)-(3): equal to Pinocchio's to round-off
        np.testing.assert_allclose(drop_log.com[i], data.com[0][:2], atol=1e-12)
        np.testing.assert_allclose(drop_log.vcom[i], data.vcom[0][:2], atol=1e-12)
        np.testing.assert_allclose(drop_log.mu_G[i], h.angular[2], atol=1e-12)
        np.testing.assert_allclose(drop_log.foot[i], q[:2], atol=0.0)


def test_zmp_is_masked_in_flight(drop_log):
    flight = drop_log.phase == 0
    assert flight.any() and (~flight).any()
    assert not drop_log.zmp_valid[flight].any()
    assert np.isnan(drop_log.zmp[~drop_log.zmp_valid]).all()
    assert np.isfinite(drop_log.zmp[drop_log.zmp_valid]).all()
    assert not drop_log.grf[flight].any() and not drop_log.tau[flight, 2].any()


def test_save_and_load_round_trip(tmp_path, drop_log):
    path = drop_log.save(tmp_path / "out" / "log.npz")
    assert [p.name for p in path.parent.iterdir()] == ["log.npz"]  # no temporary left
    loaded = SimulationLog.load(path)
    for name in ("t", "q", "v", "tau", "phase", "com", "vcom", "mu_G", "foot", "grf", "zmp_valid"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(drop_log, name), err_msg=name)
    np.testing.assert_array_equal(np.isnan(loaded.zmp), np.isnan(drop_log.zmp))
    assert [(e.time, e.kind) for e in loaded.events] == [(e.time, e.kind) for e in drop_log.events]
    assert loaded.events[0].kind == TOUCHDOWN
    assert loaded.meta == drop_log.meta and loaded.meta["integrator"] == "linearly-implicit"
    assert loaded.failure is None


def test_failure_survives_the_file(tmp_path, robot):
    q0 = standing_configuration(robot)
    log = Simulator(robot).run(ConstantController(JointCommand()), q0, np.zeros(5), 3.0).log
    loaded = SimulationLog.load(log.save(tmp_path / "fell.npz"))
    assert loaded.failure == log.failure and loaded.failure.kind == "fell"


def test_loading_a_foreign_file_fails_clearly(tmp_path):
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(SimulationError, match="not a pinhop simulation log"):
        SimulationLog.load(tmp_path / "other.npz")
    with pytest.raises(SimulationError, match="not found"):
        SimulationLog.load(tmp_path / "missing.npz")
