"""Terrain courses: surfaces and gaps, validation, the hop scheduler, closed-loop crossings.

Acceptance (issue 14): stairs up and down and the 10 deg ramp are crossed with every
foothold within 5 mm of the chosen one and theta3 at touch-down within 1 deg of its plan;
a course no feasible hop sequence can cross is refused before the run, naming the hop and
the constraint; a foot half over a gap tips.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pinhop.cli import main
from pinhop.errors import ConfigurationError
from pinhop.experiments.course import (
    builtin_courses,
    load_course,
    parse_course,
    ramp,
    random_stones,
    run_course,
    stairs,
    stepping_stones,
    support_check,
)
from pinhop.experiments.footholds import (
    CourseInfeasibleError,
    check_footholds,
    schedule_hops,
)
from pinhop.model.robot import load_robot
from pinhop.sim.surfaces import Surface, SurfaceTerrain


@pytest.fixture(scope="module")
def robot():
    return load_robot()


# -- terrain ----------------------------------------------------------------------------


def test_surfaces_gaps_and_the_profile_agree():
    t = SurfaceTerrain([
        Surface(0.0, 1.0, 0.0, 0.0), Surface(1.0, 2.0, 0.0, 0.1), Surface(2.3, 2.6, 0.2, 0.2),
    ], gap_depth=0.5)
    assert t.height(0.5) == 0.0
    assert t.height(1.5) == pytest.approx(0.05)
    assert t.slope(1.5) == pytest.approx(0.1)
    assert t.surface_at(2.1) is None and t.height(2.1) == pytest.approx(-0.5)  # a gap
    assert t.height(2.45) == pytest.approx(0.2)
    assert t.surface_at(-0.1) is None and t.surface_at(2.7) is None
    # the compiled step's pieces give the same heights
    p = t.profile()
    for x in np.linspace(-0.5, 3.0, 351):
        i = int(np.searchsorted(p.edges, x, side="right"))
        assert p.base[i] + p.slope[i] * (x - p.ref[i]) == pytest.approx(t.height(x), abs=1e-12)
    xs, ys = t.outline(-0.2, 2.8)
    assert list(xs).count(2.0) == 2 and list(xs).count(2.3) == 2  # the gap's edges drawn sharp
    assert np.all(np.diff(xs) >= 0)


@pytest.mark.parametrize(
    ("surfaces", "needle"),
    [
        ([Surface(0.0, 1.0, 0, 0), Surface(0.9, 1.5, 0, 0)], "overlap by 0.1 m"),
        ([Surface(1.0, 2.0, 0, 0), Surface(0.0, 0.5, 0, 0)], "out of order"),
        ([], "at least one surface"),
    ],
)
def test_overlapping_or_unordered_stones_are_refused(surfaces, needle):
    with pytest.raises(ConfigurationError, match=needle):
        SurfaceTerrain(surfaces)


def test_a_surface_needs_extent_and_finite_numbers():
    with pytest.raises(ConfigurationError, match="greater than x0"):
        Surface(1.0, 1.0, 0.0, 0.0)
    with pytest.raises(ConfigurationError, match="finite"):
        Surface(0.0, 1.0, math.nan, 0.0)


def test_footholds_over_gaps_or_on_short_stones_are_refused(robot):
    t = SurfaceTerrain([Surface(-0.5, 0.3, 0, 0), Surface(0.6, 0.75, 0, 0, "small stone"),
                        Surface(1.0, 1.3, 0, 0, "stone")])
    with pytest.raises(CourseInfeasibleError, match="over a gap"):
        check_footholds(t, [0.0, 0.45], robot)
    with pytest.raises(CourseInfeasibleError, match="longer than surface small stone"):
        check_footholds(t, [0.0, 0.68], robot)
    with pytest.raises(CourseInfeasibleError, match="overhangs surface stone by 0.030 m"):
        check_footholds(t, [0.0, 1.02], robot)  # heel 0.05 behind: 3 cm over the gap
    assert check_footholds(t, [0.0, 1.1], robot) == [(0.0, 0.0), (1.1, 0.0)]


# -- files ------------------------------------------------------------------------------


def test_course_files_round_trip_and_errors_name_the_input(tmp_path):
    course = ramp()
    path = tmp_path / "ramp.toml"
    path.write_text(course.to_toml())
    again = load_course(path)
    assert again.terrain.surfaces == course.terrain.surfaces
    assert again.goal_x == course.goal_x and again.start_x == course.start_x
    with pytest.raises(ConfigurationError, match="surface 0: missing 'height'"):
        parse_course({"goal_x": 1.0, "surface": [{"from": 0.0, "to": 1.0}]}, "x.toml")
    with pytest.raises(ConfigurationError, match="unknown key"):
        parse_course({"goal_x": 1.0, "surface": [], "speed": 1}, "x.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("goal_x = [")
    with pytest.raises(ConfigurationError, match="not valid TOML"):
        load_course(bad)


def test_builtin_courses_ship_and_load():
    names = set(builtin_courses())
    assert {"stairs_up", "stairs_down", "ramp", "stepping_stones", "random_stones_1"} <= names
    for name in names:
        assert load_course(name).terrain.surfaces


# -- the scheduler ----------------------------------------------------------------------


def test_scheduler_puts_toe_and_heel_on_a_stone_with_the_largest_margin(robot):
    course = stepping_stones([0.45, 0.9, 1.32], [0.0, 0.03, -0.01])
    s = schedule_hops(robot, course.terrain, course.goal_x, start_x=course.start_x)
    toe, heel = robot.params.toe_length, robot.params.heel_length
    assert len(s.hops) == 3
    for (x, y), surface in zip(s.footholds[1:], course.terrain.surfaces[1:], strict=True):
        assert surface.x0 + heel < x < surface.x1 - toe
        # the centre of the admissible part: equal margins to both edges (on the 1 cm grid)
        assert (x - heel - surface.x0) == pytest.approx(surface.x1 - toe - x, abs=1e-9)
        assert y == surface.y0
    assert all(e.feasible for e in s.evaluations)


def test_an_uncrossable_course_is_refused_before_the_run_naming_hop_and_constraint(robot):
    course = stepping_stones([0.45, 1.4], [0.0, 0.0])  # 0.95 m to the second stone
    with pytest.raises(CourseInfeasibleError, match=r"hop 1 cannot be made.*step_length") as err:
        run_course(course, robot)
    assert err.value.hop_index == 1 and err.value.constraint == "step_length"
    too_high = stepping_stones([0.45, 0.9], [0.0, 0.2])
    with pytest.raises(CourseInfeasibleError, match="hop 1.*step_height"):
        schedule_hops(robot, too_high.terrain, too_high.goal_x, start_x=too_high.start_x)


def test_a_step_too_long_for_one_hop_is_split_over_a_wide_stone(robot):
    # the last stone is 0.67 m beyond the start platform's foothold: no single hop of at
    # most 0.55 m reaches it, a wide stone between offers footholds: the step is split
    t = SurfaceTerrain([Surface(-0.6, 0.11, 0, 0), Surface(0.2, 0.75, 0, 0),
                        Surface(0.95, 1.21, 0, 0)])
    s = schedule_hops(robot, t, 1.01, start_x=-0.05)
    assert len(s.hops) >= 2
    assert all(0.28 <= h.objective.step_length <= 0.55 for h in s.hops)
    assert t.surface_at(s.footholds[1][0]) == 1
    assert all(e.feasible for e in s.evaluations)


# -- closed loop ------------------------------------------------------------------------


@pytest.mark.parametrize("make", [stairs, lambda: stairs(rise=-0.05), ramp],
                         ids=["stairs_up", "stairs_down", "ramp"])
def test_acceptance_courses_are_crossed_within_5_mm_and_1_degree(robot, make):
    result = run_course(make(), robot)
    assert result.completed, result.reason
    assert len(result.report) == len(result.schedule.hops)
    for r in result.report:
        assert abs(r.error[0]) < 5e-3, f"hop {r.index}: foot {1e3 * r.error[0]:.2f} mm off"
        assert abs(r.error[1]) < 5e-3
        assert abs(r.theta3_touchdown - r.theta3_planned) < math.radians(1.0)
        assert r.edge_margin > 0.0
    summary = result.summary()
    json.dumps(summary, allow_nan=False)
    assert summary["course"]["completed"] is True
    assert len(summary["course"]["hops"]) == len(result.report)


def test_random_stones_are_seeded():
    a, b, c = random_stones(3), random_stones(3), random_stones(4)
    assert a.terrain.surfaces == b.terrain.surfaces != c.terrain.surfaces
    gaps = [n.x0 - m.x1 for m, n in zip(a.terrain.surfaces, a.terrain.surfaces[1:], strict=False)]
    assert min(gaps) >= 0.1 - 1e-12


def test_a_foot_half_over_a_gap_tips(robot):
    # hops planned on whole stones, run where the third stone starts 3 cm after the heel
    # would: the foot lands with its heel over the gap and the ZMP passes the stone's edge
    whole = stepping_stones([0.45, 0.9], [0.0, 0.0])
    s = schedule_hops(robot, whole.terrain, whole.goal_x, start_x=whole.start_x)
    x2 = s.footholds[1][0]
    cut = SurfaceTerrain([whole.terrain.surfaces[0],
                          Surface(x2 - 0.02, x2 + 0.2, 0.0, 0.0, "cut stone"),
                          whole.terrain.surfaces[2]])
    short = run_course(whole.__class__("cut", cut, whole.goal_x, start_x=whole.start_x),
                       robot, schedule=s)
    assert not short.completed
    assert "over the edge of cut stone" in short.reason
    tip, message, _ = support_check(robot, cut, short.log)
    assert tip is not None and "tipped" in message
    # the same hops on the whole stones stand
    fine = run_course(whole, robot, schedule=s)
    assert fine.completed, fine.reason
    assert support_check(robot, whole.terrain, fine.log)[0] is None


def test_a_foot_in_a_gap_does_not_complete(robot):
    whole = stepping_stones([0.45, 0.9], [0.0, 0.0])
    s = schedule_hops(robot, whole.terrain, whole.goal_x, start_x=whole.start_x)
    no_stone = SurfaceTerrain([whole.terrain.surfaces[0], whole.terrain.surfaces[2]])
    result = run_course(whole.__class__("gap", no_stone, whole.goal_x, start_x=-0.05),
                        robot, schedule=s)
    assert not result.completed
    assert result.simulation.failure is not None or "gap" in result.reason


# -- command line -----------------------------------------------------------------------


def test_cli_runs_a_course_and_refuses_an_uncrossable_one(tmp_path, capsys):
    out = tmp_path / "stones"
    code = main(["run", "course", "stepping_stones", "--out", str(out), "--no-viz", "--quiet"])
    assert code == 0, capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["course"]["completed"] is True
    assert summary["course"]["hops"][0]["error"][0] is not None
    bad = tmp_path / "bad.toml"
    bad.write_text(stepping_stones([0.45, 1.4], [0.0, 0.0]).to_toml())
    capsys.readouterr()
    code = main(["run", "course", str(bad), "--out", str(tmp_path / "bad"), "--no-viz"])
    err = capsys.readouterr().err
    assert code == 2 and "hop 1 cannot be made" in err and "step_length" in err
    assert not (tmp_path / "bad" / "summary.json").exists()


# -- the Raibert-style baseline ----------------------------------------------------------


def test_raibert_baseline_hops_on_the_same_simulator_through_the_interface(robot):
    from pinhop.control.raibert import RaibertController, raibert_for_schedule
    from pinhop.experiments.course import Course

    flat = Course("flat", SurfaceTerrain([Surface(-0.5, 6.0, 0.0, 0.0)]), goal_x=3.2,
                  start_x=0.0)
    result = run_course(flat, robot, baseline=raibert_for_schedule)
    assert result.controller_name == "raibert"
    assert result.completed, result.reason  # 8 hops without falling, tipping or slipping
    assert len(result.report) == len(result.schedule.hops) == 8
    assert result.report[-1].actual[0] > 1.0  # it hops forward (by its own step lengths)
    # the same start as pinhop's, and only Observation in, JointCommand out
    pinhop = run_course(flat, robot, schedule=result.schedule)
    assert np.allclose(pinhop.log.q[0], result.log.q[0])
    assert isinstance(raibert_for_schedule(robot, result.schedule), RaibertController)


def test_cli_runs_the_baseline_and_reports_why_it_did_not_complete(tmp_path, capsys):
    out = tmp_path / "raibert"
    code = main(["run", "course", "stepping_stones", "--controller", "raibert", "--out",
                 str(out), "--no-viz", "--quiet"])
    assert code == 1  # it does not hit the stones: outputs written, exit 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["course"]["controller"] == "raibert"
    assert summary["course"]["completed"] is False and summary["course"]["reason"]


def test_explicit_footholds_are_flown_as_given(robot, tmp_path):
    course = stepping_stones([0.45, 0.9], [0.0, 0.02])
    chosen = schedule_hops(robot, course.terrain, course.goal_x, start_x=course.start_x)
    xs = [x for x, _ in chosen.footholds]
    text = course.to_toml().replace("start_x", "footholds = [" + ", ".join(
        repr(x + (0.01 if k == 1 else 0.0)) for k, x in enumerate(xs)) + "]\nstart_x")
    path = tmp_path / "explicit.toml"
    path.write_text(text)
    explicit = load_course(path)
    result = run_course(explicit, robot)
    assert result.completed, result.reason
    assert result.schedule.footholds[1][0] == pytest.approx(xs[1] + 0.01)
    assert all(abs(r.error[0]) < 5e-3 for r in result.report)
