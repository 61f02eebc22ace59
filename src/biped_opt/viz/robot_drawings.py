"""Side views of a robot (sagittal plane, world x to the right, z up): gait snapshots (paper
Fig. 4) and stance-leg poses (paper Fig. 8).

Each visual geometry is drawn as the convex hull of its projection onto x-z, placed by
Pinocchio's forward kinematics; a robot without visual geometry is drawn as segments between its
joint origins.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib
import numpy as np
import pinocchio as pin
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection

from biped_opt.viz._errors import VisualizationError
from biped_opt.viz.canvas import GROUND_LABEL, axes_or_new, new_axes
from biped_opt.viz.geometry import geometry_points, rgba_of
from biped_opt.viz.trajectory import check_trajectory, sample_at

__all__ = ["plot_snapshots", "plot_stance_leg_poses", "robot_outline"]


def _hull_2d(points: np.ndarray) -> np.ndarray:
    """Convex hull of 2-D points (Andrew's monotone chain), counter-clockwise, shape (H, 2)."""
    pts = np.unique(np.round(points, 12), axis=0)
    if len(pts) <= 2:
        return pts
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[np.ndarray] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[np.ndarray] = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def robot_outline(robot: Any, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Side-view outline of the robot at configuration q.

    Returns one ``(polygon (H x 2) in x-z [m], rgba, depth y [m])`` per visual geometry, sorted
    far to near for a viewer on the -y side (draw in this order).
    """
    model = robot.model
    visual = getattr(robot, "visual_model", None)
    if visual is None:
        return []
    data = model.createData()
    gdata = pin.GeometryData(visual)
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    pin.updateGeometryPlacements(model, data, visual, gdata)
    parts = []
    for g, geom in enumerate(visual.geometryObjects):
        pts = geometry_points(geom)
        if pts is None:
            continue
        m = gdata.oMg[g]
        world = pts @ m.rotation.T + m.translation
        poly = _hull_2d(world[:, [0, 2]])
        if len(poly) >= 3:
            parts.append((poly, rgba_of(geom), float(np.mean(world[:, 1]))))
    parts.sort(key=lambda p: -p[2])
    return parts


def _base_joint_count(model: pin.Model) -> int:
    """Joints of the planar base: the first joints whose coordinates lie in q[0:3]."""
    count = 0
    for j in range(1, model.njoints):
        if model.idx_qs[j] < 3:
            count += 1
        else:
            break
    return count


def _skeleton_segments(model: pin.Model, data: pin.Data) -> list[np.ndarray]:
    """Segments (2 x 2, x-z) from each non-base joint origin to its parent joint's origin."""
    n_base = _base_joint_count(model)
    segs = []
    for j in range(n_base + 1, model.njoints):
        parent = model.parents[j]
        a = data.oMi[parent].translation[[0, 2]]
        b = data.oMi[j].translation[[0, 2]]
        segs.append(np.vstack([a, b]))
    return segs


def _interp_configs(robot: Any, times: np.ndarray, qs: np.ndarray, n: int) -> np.ndarray:
    t, q = check_trajectory(times, qs, robot.model.nq)
    if int(n) != n or n < 1:
        raise VisualizationError(f"n must be an integer >= 1 (number of poses); got {n!r}")
    if n == 1:
        return q[:1]
    return sample_at(t, q, np.linspace(t[0], t[-1], int(n)), robot.model)


def plot_snapshots(
    robot: Any,
    times: np.ndarray,
    qs: np.ndarray,
    ax: Axes | None = None,
    n: int = 8,
    spacing: float | None = None,
    alpha: float = 0.9,
) -> Axes:
    """Snapshots of a gait spread along x (paper Fig. 4).

    Draws the robot at ``n`` instants evenly spaced over ``times``.  Snapshot k is drawn at its
    own base position moved forward by ``k * spacing`` [m] so that the poses do not overlap;
    ``spacing=None`` uses the widest snapshot's x extent, 0 draws the true positions.  Each
    snapshot is one ``PolyCollection`` of ``ax`` (one ``Line2D`` of joint segments for a robot
    without visual geometry); the ground is one horizontal line at z = 0.

    Args:
        robot: a loaded robot.
        times: sample times [s], shape (N,).
        qs: configurations, shape (N, nq).
        ax: where to draw (None: a new figure).
        n: number of snapshots.
        spacing: extra x offset between consecutive snapshots [m].
        alpha: opacity of the drawings.
    """
    ax = axes_or_new(ax, (9.0, 3.0))
    poses = _interp_configs(robot, times, qs, n)
    model = robot.model
    data = model.createData()
    outlines = [robot_outline(robot, q) for q in poses]
    if spacing is None:
        spacing = _default_spacing(outlines)
    xs_all = []
    for k, (q, outline) in enumerate(zip(poses, outlines, strict=True)):
        shift = np.array([k * spacing, 0.0])
        if outline:
            xs_all.append(_draw_outline(ax, outline, shift, alpha))
        else:
            pin.forwardKinematics(model, data, q)
            xs_all.append(_draw_skeleton(ax, _skeleton_segments(model, data), shift, alpha))
    allpts = np.vstack(xs_all)
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    pad = 0.05 * max(hi[0] - lo[0], hi[1] - lo[1], 1e-3)
    ax.axhline(0.0, color="0.3", lw=1.0, label=GROUND_LABEL)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(min(lo[1], 0.0) - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    return ax


def _default_spacing(outlines: list[list[tuple[np.ndarray, np.ndarray, float]]]) -> float:
    """1.1 times the widest outline's x extent [m] (0.5 m when no outline has a width)."""
    widths = [np.ptp(np.vstack([p[0] for p in o])[:, 0]) if o else 0.0 for o in outlines] or [0.0]
    spacing = 1.1 * max(widths)
    return 0.5 if spacing == 0.0 else spacing


def _draw_outline(
    ax: Axes, outline: list[tuple[np.ndarray, np.ndarray, float]], shift: np.ndarray, alpha: float
) -> np.ndarray:
    """One snapshot as a PolyCollection; returns its points (x, z) [m]."""
    polys = [p[0] + shift for p in outline]
    colours = [np.append(p[1][:3], alpha * p[1][3]) for p in outline]
    ax.add_collection(PolyCollection(polys, facecolors=colours, edgecolors="k", linewidths=0.4))
    return np.vstack(polys)


def _draw_skeleton(ax: Axes, segs: list[np.ndarray], shift: np.ndarray, alpha: float) -> np.ndarray:
    """One snapshot of a robot without visual geometry as one Line2D; returns its points."""
    if not segs:
        raise VisualizationError("the robot has no visual geometry and no joints to draw")
    pts = np.vstack([np.vstack([s, [np.nan, np.nan]]) for s in segs]) + shift
    ax.plot(pts[:, 0], pts[:, 1], "-o", color="k", lw=1.5, ms=2.5, alpha=alpha)
    return pts[np.isfinite(pts[:, 0])]


def _resolve_frame(robot: Any, foot: Any) -> str:
    feet = tuple(getattr(robot, "feet", ()) or ())
    if isinstance(foot, int) and not isinstance(foot, bool):
        if not 0 <= foot < len(feet):
            raise VisualizationError(f"foot index {foot} out of range: the robot has {len(feet)}")
        return feet[foot].frame
    if hasattr(foot, "frame"):
        return foot.frame
    for f in feet:
        if foot == f.name:
            return f.frame
    if isinstance(foot, str) and robot.model.existFrame(foot):
        return foot
    names = [f.name for f in feet] + [fr.name for fr in robot.model.frames]
    raise VisualizationError(
        f"unknown foot {foot!r}: give a Foot, an index into robot.feet, a foot name or a frame "
        f"name; available: {', '.join(names[:40])}"
    )


def _leg_chain(model: pin.Model, frame: str) -> list[int]:
    """Joint ids from the frame's parent joint up to the first joint after the planar base."""
    n_base = _base_joint_count(model)
    j = model.frames[model.getFrameId(frame)].parentJoint
    chain = []
    while j > n_base:
        chain.append(j)
        j = model.parents[j]
    if not chain:
        raise VisualizationError(f"frame {frame!r} is on the base: no leg joints above it")
    return chain


def plot_stance_leg_poses(
    robot: Any,
    trajectories: Mapping[str, tuple[np.ndarray, np.ndarray]],
    foot: Any,
    axes: Sequence[Axes] | None = None,
    n: int = 6,
    cmap: str = "viridis",
) -> list[Axes]:
    """Stance-leg pose over time at several speeds (paper Fig. 8).

    For each trajectory (label -> (times [s], qs)) one panel shows the leg of ``foot`` as a
    polyline from the sole frame through the origins of its joints up to the first joint below
    the base (the hip), at ``n`` instants evenly spaced over the trajectory, coloured from early
    (dark) to late (light).  Coordinates are x - x_sole(t0) and z [m], so the sole starts at 0.
    Each pose is one ``Line2D`` of its panel.

    Args:
        robot: a loaded robot.
        trajectories: label (e.g. ``"v = 0.2 m/s"``) -> (times, qs) of the stance phase.
        foot: the stance foot: a ``Foot``, an index into ``robot.feet``, a foot name or a frame.
        axes: one Axes per trajectory (None: a new figure with one panel each).
        n: poses per panel.
        cmap: matplotlib colormap name for the time colouring.
    """
    if not trajectories:
        raise VisualizationError("trajectories is empty: give at least one label -> (times, qs)")
    frame = _resolve_frame(robot, foot)
    model = robot.model
    chain = _leg_chain(model, frame)
    fid = model.getFrameId(frame)
    if axes is None:
        k = len(trajectories)
        axes = list(np.atleast_1d(new_axes((2.6 * k + 0.5, 3.2), ncols=k)))
    if len(axes) != len(trajectories):
        raise VisualizationError(
            f"got {len(axes)} axes for {len(trajectories)} trajectories; give one each"
        )
    colours = matplotlib.colormaps[cmap](np.linspace(0.0, 0.85, max(n, 1)))
    data = model.createData()
    for ax, (label, (times, qs)) in zip(axes, trajectories.items(), strict=True):
        poses = _interp_configs(robot, times, qs, n)
        x0 = None
        for k, q in enumerate(poses):
            pin.forwardKinematics(model, data, q)
            pin.updateFramePlacement(model, data, fid)
            pts = [data.oMf[fid].translation[[0, 2]]]
            pts += [data.oMi[j].translation[[0, 2]] for j in chain]
            pts = np.array(pts)
            if x0 is None:
                x0 = pts[0, 0]
            ax.plot(pts[:, 0] - x0, pts[:, 1], "-o", color=colours[k], lw=2.0, ms=3.0)
        ax.axhline(0.0, color="0.4", lw=0.8, zorder=0, label=GROUND_LABEL)
        ax.set_title(str(label))
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
    axes[0].set_ylabel("z [m]")
    return list(axes)
