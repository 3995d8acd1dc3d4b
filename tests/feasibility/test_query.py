"""Queries on a table, the controller's shape selection from it, and the maps."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from extras import require

require("pyarrow", "table")

from pinhop.cli import main  # noqa: E402
from pinhop.control.hopping import HoppingController  # noqa: E402
from pinhop.experiments.paper import PAPER_HOP, ExperimentConfig, run_experiment  # noqa: E402
from pinhop.feasibility import (  # noqa: E402
    FeasibilityQuery,
    NoFeasibleHopError,
    ShapeSelector,
    SweepSpec,
    read_table,
    run_sweep,
)
from pinhop.feasibility.guard import check_hop  # noqa: E402
from pinhop.planning.flight import HopObjective  # noqa: E402
from pinhop.planning.sequence import HopSpec  # noqa: E402

GRID = {
    "mode": "grid", "chunk_size": 64,
    "axes": {
        "velocity": {"range": [0.8, 1.2], "count": 3},
        "step_length": {"range": [0.35, 0.45], "count": 3},
        "touchdown_theta3": {"values": [76, 80, 84], "unit": "deg"},
        "takeoff_theta12": {"values": [40, 44], "unit": "deg"},
    },
}


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    out = tmp_path_factory.mktemp("table") / "grid.parquet"
    run_sweep(SweepSpec.from_dict(GRID), out, workers=1, progress=False)
    return read_table(out)


def test_best_is_the_largest_margin_near_the_request(table):
    query = FeasibilityQuery(table)
    np.testing.assert_allclose(query.scales, [0.2, 0.05, 0.02])  # grid steps; delta default
    request = HopObjective(1.0, 0.4, 0.0)
    choice = query.best(request)
    # brute force over the rows
    d = np.sqrt(((table["velocity"] - 1.0) / 0.2) ** 2 + ((table["step_length"] - 0.4) / 0.05) ** 2
                + (table["step_height"] / 0.02) ** 2)
    near = table["feasible"] & (d <= 1.0)
    assert near.any()
    best = np.flatnonzero(near)[np.argmax(table["min_margin"][near])]
    assert choice.row == best
    assert choice.margin == table["min_margin"][best] >= 0.0
    assert choice.touchdown.theta3 == pytest.approx(table["touchdown_theta3"][best])


def test_none_feasible_near_names_the_nearest(table):
    query = FeasibilityQuery(table)
    with pytest.raises(NoFeasibleHopError) as info:
        query.best(HopObjective(3.0, 0.4, 0.0))
    error = info.value
    assert error.nearest is not None and error.nearest.velocity <= 1.2 + 1e-12
    assert "none feasible near this request" in str(error)
    assert math.isfinite(error.distance) and error.distance > 1.0


def test_the_controller_flies_the_shapes_the_table_chooses(robot, table):
    selector = ShapeSelector(table, robot=robot)
    hops = [HopSpec(HopObjective(1.0, 0.4, 0.0), PAPER_HOP.takeoff, PAPER_HOP.touchdown)] * 4
    controller = HoppingController(robot, hops, shape_selector=selector)
    chosen = selector.choices[0]
    assert set(selector.choices) == {0, 1, 2, 3}
    # kept from hop to hop (the entries are steady-state hops)
    assert all(c.row == chosen.row for c in selector.choices.values())
    assert controller._first_flight.touchdown_shape == chosen.touchdown
    assert check_hop(robot, dataclasses.replace(
        hops[0], takeoff=chosen.takeoff, touchdown=chosen.touchdown)).feasible
    # and it hops: the chosen shapes in the closed loop
    flown = HopSpec(hops[0].objective, chosen.takeoff, chosen.touchdown)
    result = run_experiment(ExperimentConfig("table", (flown,) * 4), robot, progress=False)
    assert result.ok, result.simulation.failure


def test_pinhop_map_draws_png_and_svg(table, tmp_path, capsys):
    code = main(["map", str(table.path), "--x", "step_length", "--y", "velocity",
                 "--out", str(tmp_path)])
    assert code == 0
    written = capsys.readouterr().out.split()
    assert sorted(p.rsplit(".", 1)[1] for p in written) == ["png", "svg"]
    png = tmp_path / "feasibility_step_length_velocity.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "<svg" in (tmp_path / "feasibility_step_length_velocity.svg").read_text()[:400]


def test_the_map_cells_hold_the_best_entry(table):
    viz_maps = require("pinhop_viz.maps", "viz")
    cells = viz_maps.best_cells(table, "step_length", "velocity")
    assert cells["margin"].shape == (3, 3)
    for iy, v in enumerate((0.8, 1.0, 1.2)):
        for ix, lam in enumerate((0.35, 0.4, 0.45)):
            rows = np.isclose(table["velocity"], v) & np.isclose(table["step_length"], lam)
            margins = np.where(np.isfinite(table["min_margin"][rows]),
                               table["min_margin"][rows], -np.inf)
            assert cells["margin"][iy, ix] == margins.max()
