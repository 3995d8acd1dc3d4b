"""The playback of a stepping-stone course shows the stones (headless Chromium).

The stones are grey blocks with sky between them: along an image row just below the
stones' tops, the ground's colour comes in one run per stone in view. The same run drawn
on flat ground (the stones missing) gives a single run, which the test tells apart.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pinhop_viz.outputs import write_run_playback
from scipy import ndimage

from pinhop.experiments.course import run_course, stepping_stones
from pinhop.model.robot import load_robot
from pinhop.sim.surfaces import Surface, SurfaceTerrain
from tests.viz.test_meshcat_html import _chromium, _colour_mask, _screenshots

GROUND = (0.62, 0.60, 0.56)
GREEN = (0.10, 0.65, 0.25)


def _sky_in_the_ground_band(image: np.ndarray) -> float:
    """Largest fraction of a row that is sky between ground pixels, near the ground's top.

    Rows from the ground's top (the first row that is mostly ground-coloured) to 100 px
    below; in each row, the sky (the background's blue gradient: blue well above red, the
    grey ground is neutral) between its first and last ground pixel. Over stepping stones
    the gaps between them show the sky there; flat ground has none between its ends (the
    robot in front of it is not sky-coloured).
    """
    ground = _colour_mask(image, GROUND)
    rows = np.nonzero(ground.mean(axis=1) > 0.2)[0]
    assert rows.size, "no ground in view"
    top = int(rows[0])
    sky = image[..., 2] - image[..., 0] > 0.25
    best = 0.0
    for r in range(top, min(top + 100, image.shape[0])):
        cols = np.nonzero(ground[r])[0]
        if cols.size < 2:
            continue
        between = sky[r, cols[0]: cols[-1] + 1]
        best = max(best, float(between.sum()) / image.shape[1])
    return best


@pytest.fixture(scope="module")
def stones_run():
    return run_course(stepping_stones([0.45, 0.9, 1.32], [0.0, 0.03, -0.01]), load_robot())


def test_stepping_stone_playback_shows_the_stones_and_footholds(stones_run, tmp_path):
    browser = _chromium()
    assert stones_run.completed, stones_run.reason
    (tmp_path / "stones").mkdir()
    (tmp_path / "flat").mkdir()
    page = write_run_playback(stones_run, tmp_path / "stones")[0]
    flat = dataclasses.replace(
        stones_run,
        config=dataclasses.replace(
            stones_run.config, terrain=SurfaceTerrain([Surface(-1.0, 3.0, 0.0, 0.0)])
        ),
    )
    flat_page = write_run_playback(flat, tmp_path / "flat")[0]
    shot, shot_flat = _screenshots(browser, [page, flat_page], tmp_path)
    gaps, gaps_flat = _sky_in_the_ground_band(shot), _sky_in_the_ground_band(shot_flat)
    # the camera shows about 2.4 m of the course with the stones 0.26 m wide and 0.16-0.19 m
    # apart: the gaps are about 40 % of a row through the stones
    assert gaps > 0.15, f"the gaps between the stones show in {gaps:.0%} of a row, want > 15 %"
    assert gaps_flat < 0.05, f"flat ground shows sky in {gaps_flat:.0%} of a row"
    _, n_footholds = ndimage.label(_colour_mask(shot, GREEN))
    assert n_footholds >= 2, f"{n_footholds} chosen footholds visible, want >= 2"


def test_baseline_course_outputs_are_written(tmp_path):
    from pinhop_viz.outputs import write_run_figures

    from pinhop.control.raibert import raibert_for_schedule

    result = run_course(stepping_stones([0.45, 0.9], [0.0, 0.0]), load_robot(),
                        baseline=raibert_for_schedule)
    assert write_run_playback(result, tmp_path)[0].is_file()
    assert write_run_figures(result, tmp_path)
