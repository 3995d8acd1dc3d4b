"""The paper's figures from a run log: what is drawn, what is written, what is refused."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import matplotlib
import matplotlib.image
import numpy as np
import pytest
from pinhop_viz.figures import (
    HOP_COLUMNS,
    MAX_PLOT_POINTS,
    make_figures,
    phase_spans,
    plot_indices,
    write_figures,
)

from pinhop.errors import ConfigurationError
from pinhop.model.coordinates import paper_to_q

T_FLIGHT = T_STANCE = 0.2  # [s]
NAMES = [
    "forward_velocity",
    "foot_horizontal",
    "foot_vertical",
    "angular_momentum",
    "body_angle",
    "hop_table",
]


def synthetic_run(n_hops: int = 3, dt: float = 1e-3):
    """Arrays shaped like a section 4.1 run: flights then stances, plans only in flight."""
    rng = np.random.default_rng(42)
    t = np.arange(0.0, n_hops * (T_FLIGHT + T_STANCE), dt)
    tau = t % (T_FLIGHT + T_STANCE)
    hop = np.floor(t / (T_FLIGHT + T_STANCE))
    phase = (tau >= T_FLIGHT).astype(np.int8)
    flight = phase == 0
    s = np.clip(tau / T_FLIGHT, 0.0, 1.0)
    foot = np.column_stack([0.4 * (hop + s), np.where(flight, 0.05 * np.sin(math.pi * s), 0.0)])
    vcom = np.column_stack([np.where(flight, 1.0, 0.8), rng.normal(0.0, 0.01, t.size)])
    theta3 = np.radians(np.where(flight, 90.0 - 10.0 * s, 80.0 + 10.0 * (tau - T_FLIGHT) / 0.2))
    log = {
        "t": t,
        "phase": phase,
        "com": foot + [0.1, 0.7],
        "vcom": vcom,
        "foot": foot,
        "mu_G": np.where(flight, -0.255, 0.1 * np.sin(tau)),
        "theta3": theta3,
        "planned_vcom_x": np.where(flight, 1.0, np.nan),
        "planned_foot": foot + [0.0, 0.001],
        "planned_mu_G": np.where(flight, -0.255, np.nan),
        "planned_theta3": theta3 + 1e-3,
    }
    hops = [
        {
            "step_length": 0.4 + 1e-3 * rng.normal(),
            "flight_velocity": 1.0,
            "foot_apex": 0.054,
            "foot_apex_planned": 0.0545,
            "theta3_touchdown": math.radians(80.0),
            "zmp_margin": math.nan if i == 0 else 0.03,
            "friction_margin": 0.4,
        }
        for i in range(n_hops)
    ]
    return log, hops


def test_each_figure_draws_the_log_the_plan_and_the_stances():
    log, hops = synthetic_run()
    figures = make_figures(log, hops)
    assert list(figures) == NAMES
    expected = {
        "forward_velocity": (log["vcom"][:, 0], log["planned_vcom_x"]),
        "foot_horizontal": (log["foot"][:, 0], log["planned_foot"][:, 0]),
        "foot_vertical": (log["foot"][:, 1], log["planned_foot"][:, 1]),
        "angular_momentum": (log["mu_G"], log["planned_mu_G"]),
        "body_angle": (np.degrees(log["theta3"]), np.degrees(log["planned_theta3"])),
    }
    spans = phase_spans(log["t"], log["phase"])
    assert len(spans) == 3, "one stance per hop"
    for name, (simulated, planned) in expected.items():
        (ax,) = figures[name].axes
        sim_line, plan_line = ax.lines
        # The log has fewer rows than MAX_PLOT_POINTS: every sample is drawn, unchanged.
        np.testing.assert_array_equal(sim_line.get_xdata(), log["t"], err_msg=name)
        np.testing.assert_array_equal(sim_line.get_ydata(), simulated, err_msg=name)
        np.testing.assert_array_equal(plan_line.get_ydata(), planned, err_msg=name)
        shaded = sorted(
            (p.get_x(), p.get_x() + p.get_width()) for p in ax.patches if p.get_width() > 0
        )
        np.testing.assert_allclose(shaded, spans, atol=1e-12, err_msg=f"{name}: stance shading")
        labels = [text.get_text() for text in ax.get_legend().get_texts()]
        assert labels == ["simulated", "planned", "stance"], name


def test_stance_spans_tile_the_phase_changes():
    t = np.arange(10) * 0.1
    phase = np.array([0, 0, 1, 1, 1, 0, 0, 1, 1, 1])
    # A stance from sample i to j shades [t_i, t_(j+1)]; the last one ends at t[-1].
    np.testing.assert_allclose(phase_spans(t, phase), [(0.2, 0.5), (0.7, 0.9)], atol=1e-12)
    np.testing.assert_allclose(phase_spans(t, phase, value=0), [(0.0, 0.2), (0.5, 0.7)])


def test_long_logs_are_thinned_but_keep_every_phase_change():
    log, hops = synthetic_run(n_hops=3, dt=1e-4)  # 12000 rows
    idx = plot_indices(log["phase"])
    assert len(idx) <= MAX_PLOT_POINTS + 4 * 3 + 1  # stride + both sides of 6 changes + end
    changes = np.flatnonzero(np.diff(log["phase"]) != 0)
    assert set(changes) <= set(idx) and set(changes + 1) <= set(idx)
    assert idx[0] == 0 and idx[-1] == len(log["t"]) - 1
    (ax,) = make_figures(log, hops)["foot_vertical"].axes
    np.testing.assert_array_equal(ax.lines[0].get_ydata(), log["foot"][idx, 1])


def test_missing_plan_and_theta3_from_q():
    log, hops = synthetic_run()
    for key in ("planned_vcom_x", "planned_foot", "planned_mu_G", "planned_theta3"):
        del log[key]
    theta3 = log.pop("theta3")
    # q with theta1 + theta12 + theta23 = theta3 (theta1 wraps past 180 deg: unwrapped).
    th12, th23 = np.radians(42.0), np.radians(-9.5)
    log["q"] = np.array(
        [
            paper_to_q(th12, th23, th3 + 2.0, x, y)
            for th3, (x, y) in zip(theta3, log["foot"], strict=True)
        ]
    )
    (ax,) = make_figures(log, hops)["body_angle"].axes
    assert len(ax.lines) == 1, "no plan, no planned line"
    # atan2 then the sum of three angles: a few ulps of 1 rad, in degrees.
    np.testing.assert_allclose(
        ax.lines[0].get_ydata(),
        np.degrees(theta3 + 2.0),
        atol=1e-10,
        err_msg="theta3 recomputed from q",
    )


def test_table_shows_each_hop_in_display_units():
    log, hops = synthetic_run()
    (ax,) = make_figures(log, hops)["hop_table"].axes
    (table,) = ax.tables
    cells = table.get_celld()
    columns = ["hop"] + [c.key for c in HOP_COLUMNS]
    assert len({row for row, _ in cells}) == 1 + len(hops)
    for i, hop in enumerate(hops, start=1):
        row = {columns[col]: cells[i, col].get_text().get_text() for col in range(len(columns))}
        assert row["hop"] == str(i)
        assert float(row["step_length"]) == pytest.approx(hop["step_length"], abs=5e-5)
        assert float(row["foot_apex"]) == pytest.approx(1e3 * hop["foot_apex"], abs=5e-3)
        assert float(row["theta3_touchdown"]) == pytest.approx(80.0, abs=5e-4)
        assert row["zmp_margin"] == ("-" if i == 1 else "30.0")  # NaN shows as "-"


def test_write_figures_writes_valid_png_and_svg_atomically(tmp_path):
    log, hops = synthetic_run()
    out = tmp_path / "figures"
    paths = write_figures(log, hops, out, prefix="steady_")
    expected = [out / f"steady_{name}.{fmt}" for name in NAMES for fmt in ("png", "svg")]
    assert paths == expected
    # Nothing else in the folder: no temporary file survives the renames.
    assert sorted(out.iterdir()) == sorted(expected)
    for path in paths:
        if path.suffix == ".png":
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
            image = matplotlib.image.imread(path)
            # At least 8 in x 1.7 in at 150 dpi (the time plots are 8 x 3.4 in).
            assert image.shape[0] >= 250 and image.shape[1] >= 1200, image.shape
            assert np.ptp(image[..., :3]) > 0.5, f"{path.name} is blank"
        else:
            root = ET.parse(path).getroot()
            assert root.tag == "{http://www.w3.org/2000/svg}svg", path.name
    # SVG output carries no date: the same run gives identical files.
    again = write_figures(log, hops, tmp_path / "again", prefix="steady_")
    assert again[1].read_bytes() == paths[1].read_bytes()


def test_npz_input_and_no_window(tmp_path):
    log, hops = synthetic_run()
    npz = tmp_path / "run.npz"
    np.savez(npz, **log)
    backend = matplotlib.get_backend()
    paths = write_figures(npz, hops, tmp_path / "out")
    assert len(paths) == 2 * len(NAMES)
    assert matplotlib.get_backend() == backend, "writing figures changed the caller's backend"


def test_no_hops_gives_a_table_saying_so(tmp_path):
    log, _ = synthetic_run()
    (ax,) = make_figures(log, [])["hop_table"].axes
    assert not ax.tables and "no completed hop" in ax.texts[0].get_text()


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (lambda log, hops: log.pop("mu_G"), "missing key.*mu_G"),
        (lambda log, hops: log.update(foot=log["foot"][:-1]), r"log\['foot'\] must have shape"),
        (lambda log, hops: log.update(com=log["com"][:, :1]), r"log\['com'\]"),
        (lambda log, hops: log.update(phase=2 * log["phase"]), "phase"),
        (lambda log, hops: log.update(t=log["t"][::-1].copy()), "decreases"),
        (lambda log, hops: log["vcom"].__setitem__((3, 0), np.nan), "vcom.*NaN"),
        (lambda log, hops: log.pop("theta3"), "theta3"),
        (lambda log, hops: log.update(planned_mu_G=np.zeros(5)), "planned_mu_G"),
        (lambda log, hops: hops[1].pop("zmp_margin"), r"hops\[1\] is missing.*zmp_margin"),
        (lambda log, hops: hops[0].update(step_length="far"), r"hops\[0\]\['step_length'\]"),
    ],
)
def test_bad_input_is_a_configuration_error(tmp_path, change, needle):
    log, hops = synthetic_run()
    change(log, hops)
    with pytest.raises(ConfigurationError, match=needle):
        write_figures(log, hops, tmp_path / "out")
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_prefix_must_not_be_a_path(tmp_path):
    log, hops = synthetic_run()
    with pytest.raises(ConfigurationError, match="prefix"):
        write_figures(log, hops, tmp_path, prefix="../escape_")
