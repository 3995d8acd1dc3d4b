"""The toe/heel foot contact in closed loop: a foot over an edge tips, on its stone it stands.

The robot stands holding its posture (COG above the ankle) on a stone whose edge is near
the ankle. Simulated with the sole's support (pinhop.sim.terrain.sole_support) and the
pivoting foot (src/pivot.h's PIVOT mode, tests/sim/oracle/pivot.py), a foot whose ankle
is 2 cm short of the stone (heel over the gap, toe on the stone) rolls back over its edge
and the run fails "tipped"; 2 cm onto the stone it stands. The compiled run and the
oracle's agree step for step.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from oracle.simulator import OracleBackend
from simhelpers import posture_controller, standing_configuration

from pinhop.sim.ground import TIP_LIMIT
from pinhop.sim.simulator import FailureCriteria, Simulator
from pinhop.sim.surfaces import Surface, SurfaceTerrain
from pinhop.sim.terrain import sole_support

pytestmark = pytest.mark.usefixtures("native_or_skip")

#: A gap, then a stone from x = 0.
EDGE = SurfaceTerrain([Surface(0.0, 0.5, 0.0, 0.0, "stone")])


def _stand(robot, terrain, x, height=0.0, duration=1.0, backend="compiled", **options):
    q0 = standing_configuration(robot, cog_ahead=0.0, height=height)
    q0[0] = x
    sim = Simulator(robot, terrain=terrain, backend=backend, progress=False, **options)
    return sim.run(posture_controller(robot, q0), q0, np.zeros(5), duration)


def test_a_foot_with_its_ankle_over_a_gap_rolls_over_the_edge(robot):
    over = _stand(robot, EDGE, -0.02)
    assert over.failure is not None and over.failure.kind == "tipped", over.failure
    assert "rotated +20" in over.failure.reason and "x = 0.0000 m" in over.failure.reason
    # in contact with the stone's edge throughout (a point contact at the ankle has no
    # ground there: flight), the ankle going down over the edge, about P = (0, 0)
    assert np.all(over.log.phase == 1)
    x, y = over.log.foot[-1]
    assert y < -5e-3
    assert abs(math.atan2(y, -x)) > TIP_LIMIT
    # 2 cm onto the stone the same foot stands (its ZMP stays within the 2 cm behind)
    on = _stand(robot, EDGE, 0.02)
    assert on.failure is None, on.failure
    assert abs(on.log.foot[-1, 1]) < 1e-3 and abs(on.log.foot[-1, 0] - 0.02) < 1e-3
    assert np.all(on.log.phase == 1)


def test_the_tipping_run_agrees_with_the_oracle(robot):
    a = _stand(robot, EDGE, -0.02, duration=0.12, backend=OracleBackend())
    b = _stand(robot, EDGE, -0.02, duration=0.12)
    assert a.failure is not None and b.failure is not None
    assert a.failure.kind == b.failure.kind == "tipped"
    assert a.failure.reason == b.failure.reason
    assert len(a.log) == len(b.log) and a.steps == b.steps
    np.testing.assert_allclose(a.log.q, b.log.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.log.v, b.log.v, rtol=0, atol=1e-7)
    np.testing.assert_allclose(a.log.grf, b.log.grf, rtol=0, atol=1e-5)
    # the edge, pushed along the strut with little load across it, slips: P is dragged
    # (the stance's slip), alike on both
    strict = FailureCriteria(max_slip=5e-6)
    a = _stand(robot, EDGE, -0.02, duration=0.12, backend=OracleBackend(), failure=strict)
    b = _stand(robot, EDGE, -0.02, duration=0.12, failure=strict)
    assert b.failure is not None and b.failure.kind == "slipped", b.failure
    assert a.failure.reason == b.failure.reason and a.failure.time == b.failure.time


def test_a_foot_on_a_step_edge_is_carried_by_the_higher_surface(robot):
    # a 1 cm step down at x = 0: the ankle 1 cm past it, the heel on the upper step
    terrain = SurfaceTerrain([Surface(-0.5, 0.0, 0.01, 0.01, "upper"),
                              Surface(0.0, 0.5, 0.0, 0.0, "lower")])
    toe, heel = robot.params.toe_length, robot.params.heel_length
    s = sole_support(terrain, 0.01, toe, heel, 0.01, 0.0)
    assert (s.height, s.behind) == (0.01, heel) and s.ahead == pytest.approx(-0.01)
    # the ankle at the upper level stands on the upper step's edge (a point contact at the
    # ankle would be in flight 1 cm above the lower step), then tips over it
    result = _stand(robot, terrain, 0.01, height=0.01, duration=0.5)
    assert np.all(result.log.phase == 1)
    assert result.failure is not None and result.failure.kind == "tipped"
    assert "x = 0.0000 m, y = 0.0100 m" in result.failure.reason
    # with the ankle 1 cm before the edge the foot stands on the upper step
    on = _stand(robot, terrain, -0.01, height=0.01, duration=0.5)
    assert on.failure is None, on.failure
    assert abs(on.log.foot[-1, 1] - 0.01) < 1e-3


def test_on_a_slope_toe_and_heel_meet_the_ground_where_it_is(robot):
    # a 10 deg slope ending at x = 0.5 before a gap: a sole over its end is supported up to
    # the end along the slope, and the pivot is the slope's end point
    rise = math.tan(math.radians(10.0))
    terrain = SurfaceTerrain([Surface(0.0, 0.5, 0.0, 0.5 * rise, "ramp")])
    toe, heel = robot.params.toe_length, robot.params.heel_length
    whole = sole_support(terrain, 0.2, toe, heel, 0.2 * rise, 0.0)
    assert (whole.behind, whole.ahead) == (heel, toe) and whole.slope == pytest.approx(rise)
    tx, ty = math.cos(math.radians(10.0)), math.sin(math.radians(10.0))
    for x, end in ((0.2 - heel * tx, "heel"), (0.2 + toe * tx, "toe")):
        assert whole.height + (x - 0.2) * rise == pytest.approx(terrain.height(x)), end
    cut = sole_support(terrain, 0.45, toe, heel, 0.45 * rise, 0.0)
    assert cut.ahead == pytest.approx(0.05 / tx, rel=1e-12)
    tip_x, tip_y = 0.45 + cut.ahead * tx, cut.height + cut.ahead * ty
    assert (tip_x, tip_y) == (pytest.approx(0.5), pytest.approx(terrain.height(0.4999999)))
