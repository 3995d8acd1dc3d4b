"""Recorded Meshcat playback of a run, exported as one self-contained HTML file.

:func:`record_html` draws the robot (its visual geometry, coloured from the URDF materials),
the ground or terrain, the chosen footholds and the COG path, animates the robot at real-time
speed and writes everything, with Meshcat's viewer code inlined, into one HTML file that any
browser opens offline.

Coordinates. The robot moves in the paper's X-Y plane (X forward, Y up, Z out of the page);
Meshcat is Z up. Everything pinhop draws hangs under one root node, ``/meshcat/pinhop``,
whose transform :data:`PAPER_TO_MESHCAT` is a rotation of +90 degrees about X: paper
``(x, y, z)`` is Meshcat ``(x, -z, y)``, so a point ``(x, y)`` of the paper's plane is Meshcat
``(x, 0, y)`` (:func:`paper_to_meshcat`). Inside the root node all geometry is given in the
paper's frame (the frame Pinocchio's model uses), so ``data.oMg`` placements go in unchanged.

Camera. Meshcat's orbit controls always aim at the origin of Meshcat's world; translating
``/Cameras/default`` moves the eye but not the aim. To watch the robot, the view node
``/meshcat`` (the parent of the root node, pure translation) carries the watched point to the
origin, and follows the robot when the motion is wider than the view. So the mapping above
holds in the ``/meshcat`` frame, the frame of every drawn coordinate. The camera looks at the
plane from the paper's +Z side (Meshcat -Y), slightly from above: X to the right, Y up, as in
the paper's figures; dragging orbits about the robot.

No server. ``meshcat.Visualizer()`` normally starts ``meshcat-server``, a subprocess whose
web server (meshcat 0.3.2) listens on every interface, not only on loopback, and whose
``Visualizer.close()`` raises ``AttributeError`` (its window has no ``close``). Recording
does not need a server: the visualizer here drives :class:`SceneRecorder`, an in-process
stand-in for meshcat's window that keeps the scene tree exactly as ``meshcat-server`` does
and answers ``static_html()`` itself. No process is started and no port is opened.
"""

from __future__ import annotations

import base64
import math
import os
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
import umsgpack
from meshcat.animation import Animation
from meshcat.servers.tree import SceneTree, find_node, walk

from pinhop.atomic import write_text_atomic
from pinhop.errors import ConfigurationError, ModelError
from pinhop.model.robot import Robot

#: Transform of the root node ``/meshcat/pinhop``: +90 degrees about X, paper Y -> Meshcat Z.
PAPER_TO_MESHCAT = np.array(
    [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, -1.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
)

ROOT = "pinhop"

#: Colours (RGB in [0, 1]) of what is not part of the robot.
TERRAIN_COLOR = (0.62, 0.60, 0.56)
FOOTHOLD_COLOR = (0.10, 0.65, 0.25)
COG_PATH_COLOR = (0.80, 0.10, 0.10)

#: Depth of the ground along the paper's Z axis [m] (the robot is planar, at z = 0).
TERRAIN_DEPTH = 0.6
#: Thickness of the ground below the lowest point of the terrain profile [m].
TERRAIN_THICKNESS = 0.1
#: Thickness of the slab drawn along a sloped terrain segment [m].
SLOPE_THICKNESS = 0.04
#: Margin of flat ground drawn beyond the motion when no terrain is given [m].
GROUND_MARGIN = 1.0
FOOTHOLD_RADIUS = 0.02

#: Vertical field of view of the default camera [deg]: narrow, so the side view is nearly
#: free of perspective distortion and foot heights read true.
CAMERA_FOV_DEG = 30.0
#: Width x height of the paper's plane the camera keeps in view [m]; wide enough for the
#: whole robot (about 1.3 m tall) and four or five footholds at 0.4 m.
VIEW_WIDTH = 2.4
VIEW_HEIGHT = 1.6
#: Aspect ratio the framing assumes (a 4:3 window shows exactly VIEW_WIDTH; wider shows more).
VIEW_ASPECT = 4.0 / 3.0
#: Height of the camera above the viewed point, as a fraction of its distance (a slight
#: elevation shows the ground's depth without hiding the feet).
CAMERA_ELEVATION = 0.12
#: Time constant of the camera's smoothing when it follows the robot [s].
CAMERA_SMOOTHING_S = 0.6
#: The view's height is at least this multiple of the robot's vertical extent.
VIEW_MARGIN = 1.25

MAX_FPS = 240.0


class SceneRecorder:
    """In-process stand-in for meshcat's ``ViewerWindow``: records the scene, serves no one.

    It accepts the commands a :class:`meshcat.Visualizer` sends (``set_object``,
    ``set_transform``, ``set_property``, ``set_animation``, ``delete``), keeps them in
    meshcat's own scene tree as ``meshcat-server`` does, and builds the static HTML page from
    them. Unlike the server's page, the commands are decoded synchronously and in order, with
    the animation last, so the animation always binds to the objects it animates.
    """

    def __init__(self) -> None:
        self.tree = SceneTree()
        self.animation: bytes | None = None

    def send(self, command: Any) -> None:
        """Record one meshcat command (the ``ViewerWindow.send`` interface)."""
        data = command.lower()
        kind = data["type"]
        packed = umsgpack.packb(data)
        if kind == "set_animation":
            self.animation = packed
            return
        path = [part for part in data["path"].split("/") if part]
        if kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
            return
        node = find_node(self.tree, path)
        if kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        else:
            raise ConfigurationError(f"meshcat command '{kind}' cannot be recorded")

    def commands(self) -> list[bytes]:
        """The recorded commands in replay order (tree order, animation last)."""
        out: list[bytes] = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
        if self.animation is not None:
            out.append(self.animation)
        return out

    def get_scene(self) -> str:
        """The scene as one self-contained HTML page (the ``static_html()`` interface)."""
        viewer_js = (
            resources.files("meshcat").joinpath("viewer/dist/main.min.js").read_text("utf-8")
        )
        # A literal "</script" inside inlined code would end the script element early.
        viewer_js = viewer_js.replace("</script", "<\\/script")
        encoded = ",\n".join(
            '"' + base64.b64encode(cmd).decode("ascii") + '"' for cmd in self.commands()
        )
        return _PAGE.format(viewer_js=viewer_js, commands=encoded)


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>pinhop playback</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var commands = [
{commands}
];
for (var i = 0; i < commands.length; i++) {{
    var text = atob(commands[i]);
    var bytes = new Uint8Array(text.length);
    for (var j = 0; j < text.length; j++) {{ bytes[j] = text.charCodeAt(j); }}
    viewer.handle_command_bytearray(bytes);
}}
</script>
</body>
</html>
"""


def paper_to_meshcat(points: np.ndarray) -> np.ndarray:
    """Map points of the paper's frame to Meshcat's world frame (the root node's transform).

    Args:
        points: ``(..., 2)`` points ``(x, y)`` of the paper's plane, or ``(..., 3)`` points
            ``(x, y, z)`` of the paper's frame [m].

    Returns:
        ``(..., 3)`` Meshcat points: ``(x, y)`` -> ``(x, 0, y)``, ``(x, y, z)`` -> ``(x, -z, y)``.
    """
    pts = np.asarray(points, dtype=float)
    if pts.shape[-1] == 2:
        pts = np.concatenate([pts, np.zeros(pts.shape[:-1] + (1,))], axis=-1)
    if pts.shape[-1] != 3:
        raise ConfigurationError(f"points must have 2 or 3 coordinates, got shape {pts.shape}")
    return pts @ PAPER_TO_MESHCAT[:3, :3].T


def _hex_color(rgb: Sequence[float]) -> int:
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def _translation(x: float, y: float, z: float = 0.0) -> np.ndarray:
    mat = np.eye(4)
    mat[:3, 3] = (x, y, z)
    return mat


def _rotation_z(angle: float) -> np.ndarray:
    mat = np.eye(4)
    c, s = math.cos(angle), math.sin(angle)
    mat[:2, :2] = ((c, -s), (s, c))
    return mat


#: Meshcat's cylinder runs along its local Y axis, Pinocchio's (coal/hpp-fcl) along Z:
#: +90 degrees about X takes the first onto the second.
_CYLINDER_Y_TO_Z = np.array(
    [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, -1.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
)


def _shape(geometry: Any, name: str) -> tuple[mg.Geometry, np.ndarray]:
    """Meshcat geometry for a Pinocchio collision shape and the transform from one to the other."""
    kind = type(geometry).__name__
    if kind == "Box":
        return mg.Box(list(2.0 * np.asarray(geometry.halfSide))), np.eye(4)
    if kind == "Cylinder":
        return (
            mg.Cylinder(2.0 * float(geometry.halfLength), float(geometry.radius)),
            _CYLINDER_Y_TO_Z,
        )
    if kind == "Sphere":
        return mg.Sphere(float(geometry.radius)), np.eye(4)
    raise ModelError(
        f"visual geometry '{name}' is a {kind}; record_html draws boxes, cylinders and spheres"
    )


def _as_points(value: Any, name: str, min_rows: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ConfigurationError(f"{name} must be an (n, 2) array of (x, y) [m], got {arr.shape}")
    if arr.shape[0] < min_rows:
        raise ConfigurationError(f"{name} needs at least {min_rows} points, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{name} contains NaN or infinity")
    return arr


def _check_trajectory(
    robot: Robot, t: Any, q: Any, phase: Any, fps: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    t_arr = np.asarray(t, dtype=float)
    q_arr = np.asarray(q, dtype=float)
    nq = robot.model.nq
    if t_arr.ndim != 1 or t_arr.size == 0:
        raise ConfigurationError(f"t must be a non-empty 1-D array of times [s], got {t_arr.shape}")
    if q_arr.shape != (t_arr.size, nq):
        raise ConfigurationError(
            f"q must have shape (len(t), nq) = ({t_arr.size}, {nq}), got {q_arr.shape}"
        )
    if not (np.all(np.isfinite(t_arr)) and np.all(np.isfinite(q_arr))):
        raise ConfigurationError("t and q must be finite (NaN or infinity found)")
    steps = np.diff(t_arr)
    if np.any(steps < 0.0):
        k = int(np.argmax(steps < 0.0))
        raise ConfigurationError(
            f"t must be non-decreasing; t[{k + 1}] = {t_arr[k + 1]} s < t[{k}] = {t_arr[k]} s"
        )
    norms = np.hypot(q_arr[:, 2], q_arr[:, 3])
    if np.any(np.abs(norms - 1.0) > 1e-6):
        k = int(np.argmax(np.abs(norms - 1.0)))
        raise ConfigurationError(
            f"q[{k}, 2:4] = (cos theta1, sin theta1) must be a unit pair, its norm is "
            f"{norms[k]:.9g}"
        )
    if not (math.isfinite(fps) and 0.0 < fps <= MAX_FPS):
        raise ConfigurationError(f"fps must be in (0, {MAX_FPS:g}] frames/s, got {fps}")
    phase_arr = None
    if phase is not None:
        phase_arr = np.asarray(phase)
        if phase_arr.shape != t_arr.shape:
            raise ConfigurationError(
                f"phase must have the shape of t {t_arr.shape}, got {phase_arr.shape}"
            )
        if not np.all(np.isin(phase_arr, (0, 1))):
            raise ConfigurationError("phase must hold 0 (flight) or 1 (stance) only")
    return t_arr, q_arr, phase_arr


def _resample(
    robot: Robot, t: np.ndarray, q: np.ndarray, phase: np.ndarray | None, fps: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Configurations at the frame times t0 + k / fps (geodesic interpolation, pin.interpolate)."""
    duration = float(t[-1] - t[0])
    n_frames = int(math.floor(duration * fps + 1e-9)) + 1
    times = t[0] + np.arange(n_frames) / fps
    frames = np.empty((n_frames, q.shape[1]))
    # Index of the last sample at or before each frame time (duplicates at events: the later).
    right = np.clip(np.searchsorted(t, times, side="right"), 1, len(t) - 1) if len(t) > 1 else None
    for k, time in enumerate(times):
        if right is None:
            frames[k] = q[0]
            continue
        i1 = int(right[k])
        i0 = i1 - 1
        span = t[i1] - t[i0]
        alpha = 0.0 if span <= 0.0 else min(max((time - t[i0]) / span, 0.0), 1.0)
        frames[k] = pin.interpolate(robot.model, q[i0], q[i1], alpha)
    frame_phase = None
    if phase is not None:
        held = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 1)
        frame_phase = phase[held]
    return times, frames, frame_phase


def _robot_placements(
    robot: Robot, frames: np.ndarray, frame_phase: np.ndarray | None
) -> tuple[dict[str, tuple[mg.Geometry, tuple[float, ...], list[np.ndarray]]], np.ndarray]:
    """World transforms (paper frame) of every visual geometry at every animation frame.

    Returns:
        By geometry name: (Meshcat geometry, RGBA colour, one 4x4 transform per frame); and the
        ``(frames, model frames, 2)`` positions of all the model's frames (joints, toe, heel,
        body top), which bound the robot for the camera.
    """
    model = robot.model
    data = model.createData()
    visual = robot.visual_model
    visual_data = pin.GeometryData(visual)
    ankle = robot.ankle_frame
    ankle_placement = model.frames[ankle].placement
    shapes = []
    for obj in visual.geometryObjects:
        geometry, correction = _shape(obj.geometry, obj.name)
        color = tuple(float(c) for c in obj.meshColor)
        # The foot is massless and has no angle in q: it is drawn perpendicular to the shank
        # (its URDF pose) in flight, flat (along +X) in stance.
        on_foot = obj.parentFrame == ankle
        foot_offset = (ankle_placement.inverse() * obj.placement).homogeneous if on_foot else None
        shapes.append((obj.name, geometry, correction, color, foot_offset))
    out: dict[str, tuple[mg.Geometry, tuple[float, ...], list[np.ndarray]]] = {
        name: (geometry, color, []) for name, geometry, _, color, _ in shapes
    }
    # Frame 0 is the universe (always at the origin): not part of the robot.
    points = np.empty((len(frames), model.nframes - 1, 2))
    for k, qk in enumerate(frames):
        pin.forwardKinematics(model, data, qk)
        pin.updateFramePlacements(model, data)
        pin.updateGeometryPlacements(model, data, visual, visual_data)
        points[k] = [data.oMf[i].translation[:2] for i in range(1, model.nframes)]
        stance = frame_phase is not None and int(frame_phase[k]) == 1
        for index, (name, _, correction, _, foot_offset) in enumerate(shapes):
            if stance and foot_offset is not None:
                world = _translation(*data.oMf[ankle].translation) @ foot_offset
            else:
                world = visual_data.oMg[index].homogeneous
            out[name][2].append(world @ correction)
    return out, points


def _terrain_boxes(
    profile_x: np.ndarray, profile_y: np.ndarray
) -> list[tuple[list[float], np.ndarray]]:
    """Boxes (lengths, paper-frame transform) drawing a terrain height profile.

    A flat segment is a block from its height down to the common base; a sloped segment is a
    slab whose top face is the segment, over a block up to its lower end; a vertical segment
    (two points with one x, a step's riser) needs nothing, the blocks beside it draw it.
    """
    base = float(np.min(profile_y)) - TERRAIN_THICKNESS
    boxes: list[tuple[list[float], np.ndarray]] = []
    for x0, y0, x1, y1 in zip(
        profile_x[:-1], profile_y[:-1], profile_x[1:], profile_y[1:], strict=True
    ):
        dx, dy = float(x1 - x0), float(y1 - y0)
        if dx <= 0.0:
            continue
        low = min(y0, y1)
        if low - base > 1e-9:
            boxes.append(
                ([dx, low - base, TERRAIN_DEPTH], _translation(0.5 * (x0 + x1), 0.5 * (low + base)))
            )
        if abs(dy) > 1e-9:
            length = math.hypot(dx, dy)
            angle = math.atan2(dy, dx)
            normal = np.array([-math.sin(angle), math.cos(angle)])
            centre = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)]) - 0.5 * SLOPE_THICKNESS * normal
            boxes.append(
                (
                    [length, SLOPE_THICKNESS, TERRAIN_DEPTH],
                    _translation(*centre) @ _rotation_z(angle),
                )
            )
    return boxes


def _check_terrain(terrain_profile: Any) -> tuple[np.ndarray, np.ndarray]:
    try:
        profile_x, profile_y = terrain_profile
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(
            "terrain_profile must be a pair (x array, y array) of the height profile [m]"
        ) from exc
    px = np.asarray(profile_x, dtype=float)
    py = np.asarray(profile_y, dtype=float)
    if px.ndim != 1 or px.shape != py.shape or px.size < 2:
        raise ConfigurationError(
            f"terrain_profile x and y must be 1-D arrays of one length >= 2, got {px.shape} "
            f"and {py.shape}"
        )
    if not (np.all(np.isfinite(px)) and np.all(np.isfinite(py))):
        raise ConfigurationError("terrain_profile contains NaN or infinity")
    if np.any(np.diff(px) < 0.0):
        raise ConfigurationError("terrain_profile x must be non-decreasing (steps repeat an x)")
    return px, py


def _view_transform(x: float, y: float) -> np.ndarray:
    """Transform of the view node ``/meshcat``: takes the paper's point (x, y) to the origin."""
    return _translation(*(-paper_to_meshcat(np.array([x, y]))))


def _camera_track(centre_x: np.ndarray, fps: float, x_lo: float, x_hi: float) -> np.ndarray:
    """Watched x at each frame: fixed if the scene fits in the view, else a smoothed follow.

    The follow is a first-order low-pass of the robot's mean x, run forwards then backwards
    (no lag), kept inside the scene so the view never shows empty ground past its ends.
    """
    if x_hi - x_lo <= VIEW_WIDTH:
        return np.full(len(centre_x), 0.5 * (x_lo + x_hi))
    gain = 1.0 - math.exp(-1.0 / (fps * CAMERA_SMOOTHING_S))
    smooth = centre_x.copy()
    for k in range(1, len(smooth)):
        smooth[k] = smooth[k - 1] + gain * (smooth[k] - smooth[k - 1])
    for k in range(len(smooth) - 2, -1, -1):
        smooth[k] = smooth[k + 1] + gain * (smooth[k] - smooth[k + 1])
    half = 0.5 * VIEW_WIDTH
    return np.clip(smooth, x_lo + half, x_hi - half)


def record_html(
    robot: Robot,
    t: Any,
    q: Any,
    path: str | os.PathLike[str],
    *,
    footholds: Any = None,
    cog_path: Any = None,
    terrain_profile: Any = None,
    fps: float = 30.0,
    phase: Any = None,
    include_robot: bool = True,
    repetitions: int = 1,
) -> Path:
    """Record a run as a Meshcat animation in one self-contained HTML file.

    The trajectory is resampled at ``fps`` frames per second of simulated time
    (configurations interpolated on the model's manifold with ``pin.interpolate``) and played
    back at real-time speed. The camera looks at the paper's plane from its +Z side; it
    stands still when the whole motion fits in a 2.4 m wide view and follows the COG
    (smoothed) otherwise. Nothing is served: no process is started, no port opened.

    Args:
        robot: The robot (its ``visual_model`` boxes, cylinders and spheres are drawn in the
            colours of the URDF materials).
        t: ``(N,)`` sample times [s], non-decreasing (repeated times at events are fine).
        q: ``(N, nq)`` Pinocchio configurations at ``t``.
        path: HTML file to write (atomically: temporary file, then rename); its folder is
            created if missing.
        footholds: ``(K, 2)`` chosen footholds ``(x, y)`` [m], drawn as small green spheres.
        cog_path: ``(M, 2)`` COG positions ``(x, y)`` [m], drawn as a red line.
        terrain_profile: ``(x, y)`` arrays of the terrain's height profile [m]: x
            non-decreasing, a step repeats its x. Default: flat ground at y = 0 under the
            whole motion.
        fps: Animation frame rate [frames/s], in (0, 240].
        phase: Optional ``(N,)`` phase per sample (0 flight, 1 stance); in stance the foot is
            drawn flat (along +X) instead of perpendicular to the shank.
        include_robot: Draw the robot (False gives the same scene without it, for comparison).
        repetitions: How many times the animation plays when the page opens (>= 1).

    Returns:
        The path of the HTML file written.

    Raises:
        ConfigurationError: An input has the wrong shape, is not finite, or ``t`` decreases.
        ModelError: The visual model holds a shape other than a box, cylinder or sphere.
    """
    t_arr, q_arr, phase_arr = _check_trajectory(robot, t, q, phase, float(fps))
    if not (isinstance(repetitions, int) and repetitions >= 1):
        raise ConfigurationError(f"repetitions must be an integer >= 1, got {repetitions!r}")
    foothold_arr = None if footholds is None else _as_points(footholds, "footholds", 0)
    cog_arr = None if cog_path is None else _as_points(cog_path, "cog_path", 2)
    times, frames, frame_phase = _resample(robot, t_arr, q_arr, phase_arr, float(fps))
    placements, robot_points = _robot_placements(robot, frames, frame_phase)
    if terrain_profile is not None:
        ground_x, ground_y = _check_terrain(terrain_profile)

    # Extent of the scene (what the camera must show) and the point it watches.
    xs = [robot_points[..., 0].min(), robot_points[..., 0].max()]
    for extra in (foothold_arr, cog_arr):
        if extra is not None and len(extra):
            xs += [extra[:, 0].min(), extra[:, 0].max()]
    x_lo, x_hi = float(min(xs)), float(max(xs))
    if terrain_profile is None:
        ground_x = np.array([x_lo - GROUND_MARGIN, x_hi + GROUND_MARGIN])
        ground_y = np.zeros(2)
    # Ground heights under the scene only: a pit far down the course must not shrink the view.
    seen = ground_y[(ground_x >= x_lo) & (ground_x <= x_hi)]
    ground_lo = min(np.min(seen, initial=np.inf), *np.interp([x_lo, x_hi], ground_x, ground_y))
    y_lo = min(float(robot_points[..., 1].min()), float(ground_lo))
    y_hi = float(robot_points[..., 1].max())
    robot_centre_x = robot_points[..., 0].mean(axis=1)
    camera_x = _camera_track(robot_centre_x, float(fps), x_lo, x_hi)
    camera_y = 0.5 * (y_lo + y_hi)
    fov = math.radians(CAMERA_FOV_DEG)
    view_h = max(VIEW_HEIGHT, VIEW_WIDTH / VIEW_ASPECT, VIEW_MARGIN * (y_hi - y_lo))
    distance = 0.5 * view_h / math.tan(0.5 * fov)

    recorder = SceneRecorder()
    vis = meshcat.Visualizer(window=recorder)
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    root = vis[ROOT]
    root.set_transform(PAPER_TO_MESHCAT)

    for i, (lengths, placement) in enumerate(_terrain_boxes(ground_x, ground_y)):
        node = root["terrain"][f"segment_{i:03d}"]
        node.set_object(mg.Box(lengths), mg.MeshLambertMaterial(color=_hex_color(TERRAIN_COLOR)))
        node.set_transform(placement)
    if foothold_arr is not None:
        for i, (fx, fy) in enumerate(foothold_arr):
            node = root["footholds"][f"foothold_{i:03d}"]
            node.set_object(
                mg.Sphere(FOOTHOLD_RADIUS), mg.MeshLambertMaterial(color=_hex_color(FOOTHOLD_COLOR))
            )
            node.set_transform(_translation(fx, fy))
    if cog_arr is not None:
        points = np.vstack([cog_arr.T, np.zeros(len(cog_arr))]).astype(np.float32)
        root["cog_path"].set_object(
            mg.Line(
                mg.PointsGeometry(points), mg.LineBasicMaterial(color=_hex_color(COG_PATH_COLOR))
            )
        )

    animation = Animation(default_framerate=fps)
    if include_robot:
        for name, (geometry, color, mats) in placements.items():
            node = root["robot"][name]
            node.set_object(
                geometry,
                mg.MeshLambertMaterial(
                    color=_hex_color(color), opacity=color[3], transparent=color[3] < 1.0
                ),
            )
            node.set_transform(mats[0])
            for k, mat in enumerate(mats):
                with animation.at_frame(node, k) as frame:
                    frame.set_transform(mat)

    # The view node carries the watched point to Meshcat's origin, where the camera aims.
    view = vis["/meshcat"]
    view.set_transform(_view_transform(camera_x[0], camera_y))
    if np.ptp(camera_x) > 0.0:
        for k, cx in enumerate(camera_x):
            with animation.at_frame(view, k) as frame:
                frame.set_transform(_view_transform(cx, camera_y))
    camera_object = vis["/Cameras/default/rotated/<object>"]
    camera_object.set_property("fov", CAMERA_FOV_DEG)
    camera_object.set_property("far", 10.0 * distance)
    # In the camera's (Y-up) frame: in front of the plane (paper +Z), a little above.
    camera_object.set_property("position", [0.0, CAMERA_ELEVATION * distance, distance])

    if animation.clips:
        vis.set_animation(animation, play=True, repetitions=repetitions)
    return write_text_atomic(path, vis.static_html())
