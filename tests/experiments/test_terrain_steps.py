"""Closed loop over a step up and a step down (the planners take each hop's stepping height).

Not a paper experiment: a check that nothing assumes a single hop or flat ground. The robot
hops 0.4 m steps at 1 m/s onto a 3 cm platform and off it again, on the compliant ground.
"""

from __future__ import annotations

import numpy as np
import pytest

from pinhop.experiments.paper import PAPER_HOP, ExperimentConfig, run_experiment
from pinhop.planning.flight import PAPER_TAKEOFF, PAPER_TOUCHDOWN, HopObjective
from pinhop.planning.sequence import HopSpec
from pinhop.sim.terrain import StepTerrain

RISE = 0.03  # m


@pytest.fixture(scope="module")
def run():
    up = HopSpec(HopObjective(1.0, 0.4, RISE), PAPER_TAKEOFF, PAPER_TOUCHDOWN)
    down = HopSpec(HopObjective(1.0, 0.4, -RISE), PAPER_TAKEOFF, PAPER_TOUCHDOWN)
    hops = (PAPER_HOP, PAPER_HOP, up, PAPER_HOP, PAPER_HOP, down, PAPER_HOP, PAPER_HOP)
    # footholds near 0.4 k m: hop 2 lands on the platform [1.0, 2.2), hop 5 leaves it
    terrain = StepTerrain([1.0, 2.2], [0.0, RISE, 0.0])
    return run_experiment(ExperimentConfig(name="steps", hops=hops, terrain=terrain),
                          progress=False)


def test_hops_onto_and_off_a_platform(run):
    assert run.ok, run.simulation.failure
    heights = np.array([r.foothold[1] for r in run.records])
    # the compliant ground sinks ~0.1 mm under the foot: 0.5 mm tolerance on the heights
    np.testing.assert_allclose(heights, [0, 0, RISE, RISE, RISE, 0, 0, 0], atol=5e-4)
    steps = np.array([h.step_length for h in run.hops])
    # the section 4.1 tolerance (issue 5): every step 0.40 +- 5 mm, on the platform too
    np.testing.assert_allclose(steps, 0.4, atol=5e-3, err_msg="step lengths [m]")
    heights_stepped = [h.step_height for h in run.hops]
    np.testing.assert_allclose(heights_stepped, [0, 0, RISE, 0, 0, -RISE, 0, 0], atol=5e-4)
