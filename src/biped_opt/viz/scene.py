"""The meshcat scene of a gait playback: frames, camera, ground, robot and its animation.

The input is one half gait cycle (times [s], configurations q (N x nq)) as the optimiser returns
it.  A few cycles are built from it by the gait symmetry (``trajectory.extend_by_symmetry``,
q(t + T_h) = Pi q(t) + L e_x with Pi of eq. (6)), resampled at a fixed frame rate and played as a
looping meshcat animation of the robot's visual geometry above a tiled ground plane.

The camera looks at the sagittal (x-z) plane from the -y side (x to the right, z up), slightly
from above, at a distance that frames the whole motion.  The scene is translated so that the
centre of the motion is at the world origin, because meshcat's orbit controls always look at
the origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation

from biped_opt.viz._errors import VisualizationError
from biped_opt.viz.geometry import geometry_points, meshcat_material, meshcat_parts
from biped_opt.viz.trajectory import check_trajectory, extend_by_symmetry, resample

__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_HALF_CYCLES",
    "SCENE_ROOT",
    "CameraView",
    "PlaybackScene",
    "build_scene",
    "playback_frames",
]

DEFAULT_FPS = 30.0
DEFAULT_HALF_CYCLES = 4
CAMERA_VERTICAL_FOV_DEG = 75.0  # meshcat's default perspective camera
CAMERA_MIN_ASPECT = 4.0 / 3.0  # the framing holds for windows at least this wide
CAMERA_ELEVATION_DEG = 8.0
GROUND_TILE = 0.25  # [m] tile length along x of the ground plane
SCENE_ROOT = "biped"


def _permutation(robot: Any, nq: int) -> np.ndarray:
    symmetry = getattr(robot, "symmetry", None)
    if symmetry is None:
        raise VisualizationError(
            "the robot has no symmetry map (robot.symmetry); pass half_cycles=1 to play the "
            "given trajectory alone"
        )
    perm = np.asarray(symmetry.permutation_q(), dtype=float)
    if perm.shape != (nq, nq):
        raise VisualizationError(
            f"robot.symmetry.permutation_q() has shape {perm.shape}; expected ({nq}, {nq})"
        )
    return perm


def playback_frames(
    robot: Any,
    times: np.ndarray,
    qs: np.ndarray,
    *,
    step_length: float | None = None,
    half_cycles: int = DEFAULT_HALF_CYCLES,
    fps: float = DEFAULT_FPS,
) -> tuple[np.ndarray, np.ndarray]:
    """Frames of the playback: ``half_cycles`` half cycles built by symmetry, resampled at fps.

    Args:
        robot: a loaded robot (``.model``, ``.symmetry``).
        times: sample times of one half cycle [s], shape (N,).
        qs: configurations, shape (N, nq).
        step_length: L [m]; None infers it from the data as q[-1, 0] - q[0, 0] (the base x
            advance over the half cycle, exact for a periodic gait since Pi maps x to itself).
        half_cycles: number of half cycles to play (1 plays the input alone).
        fps: frame rate [1/s].

    Returns:
        ``(frame_times, frame_qs)``, frame times starting at 0 [s].
    """
    model = robot.model
    t, q = check_trajectory(times, qs, model.nq)
    if half_cycles != 1:
        perm = _permutation(robot, model.nq)
        length = float(q[-1, 0] - q[0, 0]) if step_length is None else float(step_length)
        t, q = extend_by_symmetry(t, q, perm, length, half_cycles)
    ft, fq = resample(t - t[0], q, fps, model)
    return ft, fq


@dataclass(frozen=True)
class CameraView:
    """Where the playback camera is, in world coordinates [m] (after the scene shift).

    The camera looks at ``target`` (the world origin) from ``position``, with world z up and a
    vertical field of view ``fov_deg`` [deg].  ``scene_offset`` is the translation applied to the
    whole scene (robot and ground) so that the motion's centre is at the origin.
    """

    position: np.ndarray
    target: np.ndarray
    fov_deg: float
    scene_offset: np.ndarray


@dataclass(frozen=True)
class PlaybackScene:
    """What was put into a meshcat scene: frames, camera and geometry placements."""

    frame_times: np.ndarray  # [s]
    frame_qs: np.ndarray
    camera: CameraView
    bounds_min: np.ndarray  # world box of the robot over all frames, before the shift [m]
    bounds_max: np.ndarray
    geometry_paths: tuple[str, ...]


def _node_name(name: str, taken: set[str]) -> str:
    base = "".join(c if (c.isalnum() or c in "_-.") else "_" for c in name) or "geometry"
    out, k = base, 1
    while out in taken:
        k += 1
        out = f"{base}_{k}"
    taken.add(out)
    return out


def _placements(model: pin.Model, visual: pin.GeometryModel, qs: np.ndarray) -> np.ndarray:
    """World placements oMg of every visual geometry at every frame, shape (F, G, 4, 4)."""
    data = model.createData()
    gdata = pin.GeometryData(visual)
    out = np.empty((qs.shape[0], visual.ngeoms, 4, 4))
    for f, q in enumerate(qs):
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, visual, gdata)
        for g in range(visual.ngeoms):
            out[f, g] = gdata.oMg[g].homogeneous
    return out


def _bounds(visual: pin.GeometryModel, placements: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for g, geom in enumerate(visual.geometryObjects):
        pts = geometry_points(geom)
        if pts is None:
            pts = np.zeros((1, 3))
        homog = np.column_stack([pts, np.ones(len(pts))])
        world = np.einsum("fij,pj->fpi", placements[:, g], homog)[..., :3]
        lo = np.minimum(lo, world.reshape(-1, 3).min(axis=0))
        hi = np.maximum(hi, world.reshape(-1, 3).max(axis=0))
    if not np.all(np.isfinite(lo)):
        lo, hi = np.zeros(3), np.zeros(3)
    return lo, hi


def _camera(lo: np.ndarray, hi: np.ndarray) -> CameraView:
    lo = np.minimum(lo, [np.inf, np.inf, 0.0])  # keep the ground line (z = 0) in view
    centre = 0.5 * (lo + hi)
    offset = np.array([-centre[0], 0.0, -centre[2]])
    half = 0.5 * (hi - lo)
    margin = 1.2
    hx = max(margin * half[0], 0.05)
    hz = max(margin * half[2], 0.05)
    tan_v = math.tan(math.radians(CAMERA_VERTICAL_FOV_DEG / 2.0))
    tan_h = tan_v * CAMERA_MIN_ASPECT
    # distance from the target to the nearest robot plane, plus the robot's depth in front of it
    distance = max(hz / tan_v, hx / tan_h) + max(abs(lo[1]), abs(hi[1]))
    el = math.radians(CAMERA_ELEVATION_DEG)
    position = np.array([0.0, -distance * math.cos(el), distance * math.sin(el)])
    return CameraView(position, np.zeros(3), CAMERA_VERTICAL_FOV_DEG, offset)


def _translation(p: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = p
    return m


def _add_ground(vis: meshcat.Visualizer, lo: np.ndarray, hi: np.ndarray) -> None:
    x0 = GROUND_TILE * math.floor((lo[0] - 1.0) / GROUND_TILE)
    x1 = GROUND_TILE * math.ceil((hi[0] + 1.0) / GROUND_TILE)
    depth = max(1.0, 2.0 * max(abs(lo[1]), abs(hi[1])) + 0.5)
    thickness = 0.01
    colours = (0x8C8C8C, 0xB4B4B4)
    n = int(round((x1 - x0) / GROUND_TILE))
    for k in range(n):
        tile = vis[SCENE_ROOT]["ground"][f"tile{k:03d}"]
        box = mg.Box([GROUND_TILE, depth, thickness])
        idx = int(round(x0 / GROUND_TILE)) + k
        tile.set_object(box, mg.MeshLambertMaterial(color=colours[idx % 2]))
        centre = np.array([x0 + (k + 0.5) * GROUND_TILE, 0.0, -0.5 * thickness])
        tile.set_transform(_translation(centre))


def build_scene(
    vis: meshcat.Visualizer,
    robot: Any,
    times: np.ndarray,
    qs: np.ndarray,
    *,
    step_length: float | None = None,
    half_cycles: int = DEFAULT_HALF_CYCLES,
    fps: float = DEFAULT_FPS,
    robot_visible: bool = True,
) -> PlaybackScene:
    """Fill a meshcat visualiser with the ground, the robot and a looping animation.

    Args:
        vis: a meshcat visualiser (live or recording).
        robot: a loaded robot (``.model``, ``.visual_model``, ``.symmetry``).
        times, qs: one half cycle [s], (N x nq).
        step_length, half_cycles, fps: see ``playback_frames``.
        robot_visible: False leaves the robot out (same ground and camera), for comparisons.
    """
    visual = getattr(robot, "visual_model", None)
    if visual is None or visual.ngeoms == 0:
        raise VisualizationError(
            f"robot {getattr(robot, 'name', '?')!r} has no visual geometry to play; load it from "
            "a URDF with <visual> elements"
        )
    ft, fq = playback_frames(
        robot, times, qs, step_length=step_length, half_cycles=half_cycles, fps=fps
    )
    placements = _placements(robot.model, visual, fq)
    lo, hi = _bounds(visual, placements)
    camera = _camera(lo, hi)

    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    vis[SCENE_ROOT].set_transform(_translation(camera.scene_offset))
    _add_ground(vis, lo, hi)

    nodes = _add_robot(vis, visual, placements, robot_visible)
    animation = Animation(default_framerate=fps)
    for f, t in enumerate(ft):
        with animation.at_frame(vis, float(t * fps)) as frame:
            for g, name in nodes:
                frame[SCENE_ROOT]["robot"][name].set_transform(placements[f, g])
    vis.set_animation(animation, play=True, repetitions=math.inf)

    cam = vis["/Cameras/default/rotated/<object>"]
    # the camera's parent "rotated" maps its local (x, y, z) to world (x, -z, y)
    p = camera.position
    cam.set_property("position", [float(p[0]), float(p[2]), float(-p[1])])
    paths = tuple(f"{SCENE_ROOT}/robot/{name}" for _, name in nodes)
    return PlaybackScene(ft, fq, camera, lo, hi, paths)


def _add_robot(
    vis: meshcat.Visualizer,
    visual: pin.GeometryModel,
    placements: np.ndarray,
    robot_visible: bool,
) -> list[tuple[int, str]]:
    """One node per visual geometry, at its first-frame placement; ``(geometry index, node)``.

    With ``robot_visible`` False the nodes get no objects (same scene, robot left out).
    """
    taken: set[str] = set()
    robot_vis = vis[SCENE_ROOT]["robot"]
    nodes = []
    for g, geom in enumerate(visual.geometryObjects):
        name = _node_name(geom.name, taken)
        node = robot_vis[name]
        nodes.append((g, name))
        if robot_visible:
            material = meshcat_material(geom)
            for i, part in enumerate(meshcat_parts(geom)):
                node[f"part{i}"].set_object(part.geometry, material)
                node[f"part{i}"].set_transform(part.transform)
        node.set_transform(placements[0, g])
    return nodes
