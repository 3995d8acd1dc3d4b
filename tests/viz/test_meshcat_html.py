"""Recorded Meshcat playback: scene contents, coordinate mapping, timing, and a real render.

The scene is checked by decoding the commands embedded in the HTML (what the browser will
replay), against Pinocchio's own geometry placements. The render test opens the page in
headless Chromium and compares screenshots with and without the robot.
"""

from __future__ import annotations

import base64
import math
import os
import re
import shutil
import subprocess
from pathlib import Path

import matplotlib.image
import meshcat.servers.zmqserver
import meshcat.visualizer
import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from pinhop_viz.meshcat_html import PAPER_TO_MESHCAT, paper_to_meshcat, record_html
from scipy import ndimage

from pinhop.errors import ConfigurationError
from pinhop.model.coordinates import paper_to_q
from pinhop.model.robot import load_robot

# Take-off and touch-down shapes of section 4.1 (theta12, theta23, theta3) [deg].
TAKE_OFF = np.radians([42.0, -9.5, 90.0])
TOUCH_DOWN = np.radians([44.0, -42.5, 80.0])
STEP = 0.4  # [m]
APEX = 0.05  # [m]
BODY_BLUE = (0.0, 0.45, 0.74)


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def hop_trajectory(robot, n_hops: int, dt: float, t_flight: float = 0.2, t_stance: float = 0.2):
    """A plausible hopping motion: shapes blended linearly, foot on a sine arc in flight.

    Returns t (N,), q (N, nq), phase (N,), footholds (n_hops + 1, 2), COG (N, 2).
    """
    qs, phases = [], []
    n_flight, n_stance = round(t_flight / dt), round(t_stance / dt)
    for hop in range(n_hops):
        x0 = STEP * hop
        for k in range(n_flight):
            s = k / n_flight
            shape = TAKE_OFF + (TOUCH_DOWN - TAKE_OFF) * s
            qs.append(paper_to_q(*shape, x0 + STEP * s, APEX * math.sin(math.pi * s)))
            phases.append(0)
        for k in range(n_stance):
            s = k / n_stance
            shape = TOUCH_DOWN + (TAKE_OFF - TOUCH_DOWN) * s
            qs.append(paper_to_q(*shape, x0 + STEP, 0.0))
            phases.append(1)
    q = np.array(qs)
    t = dt * np.arange(len(q))
    data = robot.model.createData()
    cog = np.array([pin.centerOfMass(robot.model, data, qk)[:2] for qk in q])
    footholds = np.array([[STEP * h, 0.0] for h in range(n_hops + 1)])
    return t, q, np.array(phases), footholds, cog


def decode_commands(html: str) -> list[dict]:
    """The meshcat commands the page replays, decoded."""
    match = re.search(r"var commands = \[(.*?)\];", html, re.S)
    assert match, "the page holds no command list"
    return [
        umsgpack.unpackb(base64.b64decode(item.strip().strip('"')))
        for item in match.group(1).split(",")
        if item.strip()
    ]


def transforms(commands: list[dict]) -> dict[str, np.ndarray]:
    """Static set_transform matrices by path (meshcat sends them column-major)."""
    return {
        c["path"]: np.array(c["matrix"]).reshape(4, 4).T
        for c in commands
        if c["type"] == "set_transform"
    }


def animation_clips(commands: list[dict]) -> dict[str, dict]:
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    return {a["path"]: a["clip"] for a in anim["animations"]}


def test_paper_plane_maps_to_meshcat_x0y():
    rng = np.random.default_rng(42)
    pts = rng.uniform(-3.0, 3.0, size=(20, 2))
    expected = np.column_stack([pts[:, 0], np.zeros(len(pts)), pts[:, 1]])
    # Exact rotation by a matrix of 0 and +-1: equal to rounding.
    np.testing.assert_allclose(paper_to_meshcat(pts), expected, atol=1e-15)
    homogeneous = np.column_stack([pts, np.zeros(len(pts)), np.ones(len(pts))])
    np.testing.assert_allclose(
        (PAPER_TO_MESHCAT @ homogeneous.T).T[:, :3],
        expected,
        atol=1e-15,
        err_msg="the root transform and paper_to_meshcat disagree",
    )


def test_recorded_scene_puts_the_robot_where_pinocchio_does(robot, tmp_path):
    t, q, phase, footholds, cog = hop_trajectory(robot, 1, 0.01)
    html = record_html(
        robot, t, q, tmp_path / "run.html", footholds=footholds, cog_path=cog
    ).read_text()
    commands = decode_commands(html)
    mats = transforms(commands)
    np.testing.assert_allclose(mats["/meshcat/pinhop"], PAPER_TO_MESHCAT, atol=1e-15)
    data = robot.model.createData()
    gdata = pin.GeometryData(robot.visual_model)
    pin.forwardKinematics(robot.model, data, q[0])
    pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
    for index, obj in enumerate(robot.visual_model.geometryObjects):
        in_meshcat = PAPER_TO_MESHCAT @ mats[f"/meshcat/pinhop/robot/{obj.name}"]
        centre = gdata.oMg[index].translation
        # Same float64 products in another order: a few ulps.
        np.testing.assert_allclose(
            in_meshcat[:3, 3],
            [centre[0], 0.0, centre[1]],
            atol=1e-12,
            err_msg=f"{obj.name}: a paper point (x, y) must land at meshcat (x, 0, y)",
        )
    for i, (fx, fy) in enumerate(footholds):
        np.testing.assert_allclose(
            (PAPER_TO_MESHCAT @ mats[f"/meshcat/pinhop/footholds/foothold_{i:03d}"])[:3, 3],
            [fx, 0.0, fy],
            atol=1e-15,
        )
    (line,) = [c for c in commands if c["path"] == "/meshcat/pinhop/cog_path"]
    position = line["object"]["geometries"][0]["data"]["attributes"]["position"]
    assert position["itemSize"] == 3
    drawn = np.frombuffer(position["array"].data, dtype=np.float32).reshape(-1, 3)
    # float32 vertices (what WebGL takes): 1e-6 relative.
    np.testing.assert_allclose(
        drawn,
        np.column_stack([cog, np.zeros(len(cog))]),
        rtol=1e-6,
        atol=1e-7,
        err_msg="COG path vertices (paper frame, z = 0)",
    )


def test_animation_plays_in_real_time_and_matches_the_motion(robot, tmp_path):
    fps = 30.0
    # Samples at 120 Hz: every 4th one falls on an animation frame, so the expected pose
    # at a frame is a sample's, computed without interpolation.
    t, q, phase, _, _ = hop_trajectory(robot, 1, 1.0 / 120.0)
    t = t + 1.5  # a run does not have to start at t = 0
    html = record_html(robot, t, q, tmp_path / "run.html", fps=fps, phase=phase).read_text()
    clips = animation_clips(decode_commands(html))
    duration = t[-1] - t[0]
    n_frames = math.floor(duration * fps + 1e-9) + 1
    data = robot.model.createData()
    gdata = pin.GeometryData(robot.visual_model)
    body = robot.visual_model.getGeometryId("body_0")
    clip = clips["/meshcat/pinhop/robot/body_0"]
    assert clip["fps"] == fps
    (track,) = [tr for tr in clip["tracks"] if tr["name"] == ".position"]
    # Keys are frame numbers; the viewer plays key k at k / fps seconds: real time.
    times = np.array([key["time"] for key in track["keys"]]) / clip["fps"]
    np.testing.assert_allclose(times, np.arange(n_frames) / fps, atol=1e-12)
    assert times[-1] == pytest.approx(duration, abs=1.0 / fps)
    for k in range(0, n_frames, 5):
        pin.forwardKinematics(robot.model, data, q[4 * k])
        pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
        # pin.interpolate at alpha = 0 returns the sample itself (to rounding).
        np.testing.assert_allclose(
            track["keys"][k]["value"],
            gdata.oMg[body].translation,
            atol=1e-12,
            err_msg=f"body position at frame {k}",
        )


def test_foot_is_drawn_flat_in_stance_and_with_the_shank_in_flight(robot, tmp_path):
    t, q, phase, _, _ = hop_trajectory(robot, 1, 1.0 / 30.0)
    html = record_html(robot, t, q, tmp_path / "run.html", phase=phase).read_text()
    clip = animation_clips(decode_commands(html))["/meshcat/pinhop/robot/foot_0"]
    (track,) = [tr for tr in clip["tracks"] if tr["name"] == ".quaternion"]
    for k, key in enumerate(track["keys"]):
        x, y, z, w = key["value"]  # three.js order
        tilt = 2.0 * math.atan2(z, w)  # rotation about the paper's Z
        theta1 = math.atan2(q[k, 3], q[k, 2])
        # Foot frame = shank frame turned by -90 deg in flight; horizontal in stance.
        expected = 0.0 if phase[k] == 1 else theta1 - math.pi / 2
        assert abs(x) < 1e-12 and abs(y) < 1e-12
        assert math.remainder(tilt - expected, 2 * math.pi) == pytest.approx(0.0, abs=1e-9), (
            f"frame {k} (phase {phase[k]}): foot at {math.degrees(tilt):.3f} deg, "
            f"expected {math.degrees(expected):.3f} deg"
        )


def test_terrain_blocks_follow_the_height_profile(robot, tmp_path):
    t, q, _, _, _ = hop_trajectory(robot, 1, 0.02)
    profile_x = np.array([-1.0, 0.3, 0.3, 0.9, 0.9, 3.0])
    profile_y = np.array([0.0, 0.0, 0.08, 0.08, -0.05, -0.05])
    html = record_html(
        robot, t, q, tmp_path / "run.html", terrain_profile=(profile_x, profile_y)
    ).read_text()
    commands = decode_commands(html)
    mats = transforms(commands)
    tops = []
    for c in commands:
        if c["type"] == "set_object" and "/terrain/" in c["path"]:
            box = c["object"]["geometries"][0]
            centre = mats[c["path"]][:3, 3]
            tops.append(
                (
                    centre[0] - box["width"] / 2,
                    centre[0] + box["width"] / 2,
                    centre[1] + box["height"] / 2,
                )
            )
    expected = [(-1.0, 0.3, 0.0), (0.3, 0.9, 0.08), (0.9, 3.0, -0.05)]
    # One block per flat segment, its top face at the profile's height.
    np.testing.assert_allclose(sorted(tops), expected, atol=1e-12)


def test_page_is_self_contained_and_written_atomically(robot, tmp_path):
    t, q, _, _, _ = hop_trajectory(robot, 1, 0.02)
    out = tmp_path / "nested" / "run.html"
    assert record_html(robot, t, q, out) == out
    html = out.read_text()
    assert "<script src=" not in html.replace(" ", "")
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", html), (
        "the page loads something from the network"
    )
    assert "MeshCat.Viewer" in html
    assert sorted(p.name for p in out.parent.iterdir()) == ["run.html"], "temporary file left"
    # A failing call leaves the previous file untouched and no temporary file.
    before = out.read_bytes()
    with pytest.raises(ConfigurationError):
        record_html(robot, t, q[:, :4], out)
    assert out.read_bytes() == before
    assert sorted(p.name for p in out.parent.iterdir()) == ["run.html"]


def _child_pids() -> set[int]:
    """Every live descendant of this process."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    found, frontier = set(), {os.getpid()}
    while frontier:
        frontier = {pid for pid, ppid in parents.items() if ppid in frontier} - found
        found |= frontier
    return found


def test_recording_starts_no_server_and_leaves_no_process(robot, tmp_path, monkeypatch):
    def no_server(*args, **kwargs):
        raise AssertionError("record_html started meshcat-server")

    monkeypatch.setattr(meshcat.servers.zmqserver, "start_zmq_server_as_subprocess", no_server)
    monkeypatch.setattr(meshcat.visualizer, "start_zmq_server_as_subprocess", no_server)
    before = _child_pids()
    t, q, _, _, _ = hop_trajectory(robot, 1, 0.02)
    record_html(robot, t, q, tmp_path / "run.html")
    assert _child_pids() <= before, "record_html left a process behind"


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"t": np.array([0.0, 0.2, 0.1])}, "non-decreasing"),
        ({"q": np.zeros((3, 6))}, "unit pair"),
        ({"fps": 0.0}, "fps"),
        ({"footholds": np.zeros((2, 3))}, "footholds"),
        ({"cog_path": np.array([[0.0, np.nan], [1.0, 1.0]])}, "cog_path"),
        ({"terrain_profile": (np.array([0.0, 1.0, 0.5]), np.zeros(3))}, "non-decreasing"),
        ({"phase": np.array([0, 2, 1])}, "phase"),
    ],
)
def test_bad_input_is_a_configuration_error(robot, tmp_path, kwargs, needle):
    t = np.array([0.0, 0.1, 0.2])
    q = np.array([paper_to_q(*TAKE_OFF, 0.1 * k, 0.0) for k in range(3)])
    args = {"t": t, "q": q} | kwargs
    with pytest.raises(ConfigurationError, match=needle):
        record_html(robot, args.pop("t"), args.pop("q"), tmp_path / "x.html", **args)
    assert not (tmp_path / "x.html").exists()


# --- rendering in a real browser ---------------------------------------------------------

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=800,600",
    # Virtual time: the 0.8 s animation has ended long before, the pose is its last frame.
    "--virtual-time-budget=3000",
]


CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "chromium", "chromium-browser")


def _chromium(candidates: tuple[str, ...] = CHROMIUM_CANDIDATES) -> str:
    """The browser's path; without one, fail under CI (it must be installed), else skip."""
    for name in candidates:
        path = shutil.which(name)
        if path:
            return path
    message = f"headless Chromium is not installed (looked for {', '.join(candidates)})"
    if os.environ.get("CI"):
        pytest.fail(message + "; CI must install it (.ci/run does)")
    pytest.skip(message)


def test_missing_browser_fails_in_ci_and_skips_elsewhere(monkeypatch):
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="not installed"):
        _chromium(("/nonexistent/chromium",))
    monkeypatch.delenv("CI")
    with pytest.raises(pytest.skip.Exception):
        _chromium(("/nonexistent/chromium",))


def _screenshots(browser: str, pages: list[Path], tmp_path: Path) -> list[np.ndarray]:
    """Render the pages in parallel; one RGB array in [0, 1] per page."""
    procs = []
    for i, page in enumerate(pages):
        png = tmp_path / f"shot_{i}.png"
        cmd = [
            browser,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={tmp_path / f'profile_{i}'}",
            f"--screenshot={png}",
            page.as_uri(),
        ]
        procs.append((png, subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)))
    images = []
    for png, proc in procs:
        try:
            _, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
        assert png.is_file(), (
            f"Chromium wrote no screenshot (exit {proc.returncode}): {err[-2000:]!r}"
        )
        images.append(matplotlib.image.imread(png)[..., :3])
    return images


def _colour_mask(image: np.ndarray, rgb: tuple[float, float, float]) -> np.ndarray:
    """Pixels whose chromaticity is that of ``rgb`` (any brightness the lights give it)."""
    norm = np.linalg.norm(image, axis=-1, keepdims=True)
    chroma = image / np.maximum(norm, 1e-6)
    target = np.asarray(rgb) / np.linalg.norm(rgb)
    # 0.08: Lambert shading scales a colour, keeping its chromaticity; 0.08 absorbs
    # antialiasing and 8-bit rounding, while the sky (>= 0.35 away from every link colour)
    # and the grey ground (>= 0.5) stay out.
    return (np.linalg.norm(chroma - target, axis=-1) < 0.08) & (norm[..., 0] > 0.15)


def test_browser_shows_the_robot_the_footholds_and_the_ground(robot, tmp_path):
    browser = _chromium()
    t, q, phase, footholds, cog = hop_trajectory(robot, 2, 0.01)
    common = dict(footholds=footholds, cog_path=cog, phase=phase)
    with_robot = record_html(robot, t, q, tmp_path / "robot.html", **common)
    without = record_html(robot, t, q, tmp_path / "empty.html", include_robot=False, **common)
    shot, empty = _screenshots(browser, [with_robot, without], tmp_path)
    assert shot.shape == empty.shape == (600, 800, 3)

    changed = np.any(np.abs(shot - empty) > 0.1, axis=-1)
    # The links' side silhouettes cover about 0.12 m^2 of a 2.4 m x 1.8 m view (2.7 % of
    # the pixels); 1 % allows for perspective and the ground hiding the foot.
    assert changed.mean() > 0.01, f"only {changed.mean():.2%} of the pixels show the robot"
    rows, cols = np.nonzero(changed)
    assert rows.min() > 5 and rows.max() < 594 and cols.min() > 5 and cols.max() < 794, (
        "the robot touches the image border: it is not framed whole"
    )

    for name, rgb, min_pixels in [
        ("body", BODY_BLUE, 2000),  # 0.666 m x 0.12 m at about 330 px/m: ~8000 px
        ("upper_leg", (0.93, 0.69, 0.13), 300),  # 0.308 m x 0.06 m: ~2000 px
        ("lower_leg", (0.85, 0.33, 0.10), 300),  # 0.342 m x 0.05 m: ~1900 px
    ]:
        in_shot = int(_colour_mask(shot, rgb).sum())
        in_empty = int(_colour_mask(empty, rgb).sum())
        assert in_shot > min_pixels, f"{name}: {in_shot} pixels of its colour, want > {min_pixels}"
        assert in_empty < 50, f"{name}'s colour appears without the robot ({in_empty} pixels)"

    # Footholds: one green blob each, all three in view (the foot may hide the last one).
    for image, minimum in ((empty, 3), (shot, 2)):
        _, n_blobs = ndimage.label(_colour_mask(image, (0.10, 0.65, 0.25)))
        assert n_blobs >= minimum, f"{n_blobs} foothold markers visible, want >= {minimum}"
    ground = _colour_mask(empty, (0.62, 0.60, 0.56))
    assert ground.mean() > 0.05, "the ground is not in view"
