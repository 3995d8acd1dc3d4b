"""The recorder's derived rows and its hand-over of the buffers to the finished log."""

import numpy as np

from pinhop.model.analytic import angular_momentum, cog_position, cog_velocity
from pinhop.model.coordinates import q_to_paper, v_to_paper
from pinhop.sim.log import LogRecorder, derived_rows


def _states(n: int, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 6))
    theta1 = rng.uniform(-np.pi, np.pi, n)
    q[:, 2], q[:, 3] = np.cos(theta1), np.sin(theta1)
    return q, rng.normal(size=(n, 5))


def test_derived_rows_are_the_analytic_functions_bit_for_bit(robot):
    params = robot.params
    q, v = _states(2000)
    c, s = q[:, 2], q[:, 3]
    theta3 = np.arctan2(s, c) + q[:, 4] + q[:, 5]
    xdot, ydot = c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]
    theta3dot = v[:, 2] + v[:, 3] + v[:, 4]
    com = np.stack(cog_position(params, q[:, 0], q[:, 1], q[:, 4], q[:, 5], theta3), axis=-1)
    vcom = np.stack(cog_velocity(params, q[:, 4], q[:, 5], theta3, xdot, ydot, v[:, 3],
                                 v[:, 4], theta3dot), axis=-1)
    mu_g = angular_momentum(params, q[:, 4], q[:, 5], v[:, 3], v[:, 4], theta3dot)
    rows = derived_rows(params, q, v)
    assert np.array_equal(rows["com"], com)
    assert np.array_equal(rows["vcom"], vcom)
    assert np.array_equal(rows["mu_G"], mu_g)
    # and the paper's coordinates are the ones of q_to_paper / v_to_paper (to round-off)
    paper_q = q_to_paper(q[7])
    paper_v = v_to_paper(q[7], v[7])
    np.testing.assert_allclose(cog_position(params, *paper_q), com[7], atol=1e-12)
    np.testing.assert_allclose(cog_velocity(params, *paper_q[2:], *paper_v), vcom[7], atol=1e-12)


def test_derived_rows_of_no_rows(robot):
    rows = derived_rows(robot.params, np.zeros((0, 6)), np.zeros((0, 5)))
    assert rows["com"].shape == (0, 2) and rows["vcom"].shape == (0, 2)
    assert rows["mu_G"].shape == (0,)


def test_finished_log_keeps_its_rows_when_the_recorder_goes_on(robot):
    q, v = _states(40)
    recorder = LogRecorder(capacity=16)
    for i in range(30):
        recorder.append(0.01 * i, q[i], v[i], np.zeros(5), i % 2 == 0, q[i, :2], np.zeros(2),
                        0.1 if i % 2 == 0 else None)
    log = recorder.finish(robot.params)
    snapshot = {name: getattr(log, name).copy() for name in ("t", "q", "v", "zmp")}
    assert len(log) == 30 and np.array_equal(log.q, q[:30])
    assert np.isnan(log.zmp[1::2]).all() and (log.zmp[::2] == 0.1).all()
    # rows recorded after finish() go to new buffers: the finished log does not change
    for i in range(30, 40):
        recorder.append(0.01 * i, -q[i], v[i], np.ones(5), True, q[i, :2], np.ones(2), 0.2)
    buffers, start, limit = recorder.writable()
    buffers["q"][start:limit] = 7.0
    for name, before in snapshot.items():
        assert np.array_equal(getattr(log, name), before, equal_nan=True), name
    again = recorder.finish(robot.params)
    assert len(again) == 40
    assert np.array_equal(again.q[:30], q[:30]) and np.array_equal(again.q[30:], -q[30:40])


def test_finished_log_holds_exactly_its_rows(robot):
    q, v = _states(100)
    recorder = LogRecorder(capacity=4096)
    for i in range(100):
        recorder.append(0.01 * i, q[i], v[i], np.zeros(5), True, q[i, :2], np.zeros(2), None)
    kept = recorder.writable()[0]["v"][:3]  # a view of a buffer: that one is copied instead
    log = recorder.finish(robot.params)
    for name in ("t", "q", "tau", "phase", "foot", "grf", "zmp", "zmp_valid", "saturated"):
        array = getattr(log, name)
        assert len(array) == 100 and array.base is not None  # a view of the shrunk buffer
        assert array.base.shape[0] == 100, name  # no 4096-row buffer kept alive
    assert np.array_equal(log.v, v[:100]) and log.v.base is not kept.base
    assert np.array_equal(kept, v[:3])
