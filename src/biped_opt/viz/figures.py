"""Figures of gaits and studies like the paper's (matplotlib, Agg canvas, PNG and PDF).

Robot drawings are side views of the sagittal plane (world x to the right, z up): each visual
geometry is drawn as the convex hull of its projection onto x-z, placed by Pinocchio's forward
kinematics; a robot without visual geometry is drawn as segments between its joint origins.

Table schema
------------
The study functions read a table of cases: a ``pandas.DataFrame``, or any iterable of mappings
(e.g. rows of ``csv.DictReader``; numbers may be strings, empty cells are missing values).
Columns read:

============  ========  ===========================================================
column        unit      meaning
============  ========  ===========================================================
gait          -         ``"walk"`` or ``"run"``
actuation     -         ``"rigid"`` or ``"soft"``
speed         [m/s]     forward speed v
clearance     [m]       minimum swing foot clearance f_h
status        -         solver status; rows whose status is not in ``statuses``
                        (default ``CONVERGED_STATUSES``) are left out
cot           [-]       cost of transport, eq. (7)
kzz_mean      [N/m]     mean over the half cycle of K_zz of the stance leg, eq. (15)
kzz_min       [N/m]     its minimum
kzz_max       [N/m]     its maximum
============  ========  ===========================================================

Every plotting function draws into ``ax`` (or a new figure on an Agg canvas when ``ax`` is None)
and returns the Axes; ``save_figure`` writes PNG and PDF.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # no display is ever needed; a no-op when pyplot already chose Agg

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from biped_opt.viz._errors import VisualizationError  # noqa: E402
from biped_opt.viz.geometry import geometry_points, rgba_of  # noqa: E402
from biped_opt.viz.trajectory import check_trajectory, sample_at  # noqa: E402

__all__ = [
    "CONVERGED_STATUSES",
    "GAITS",
    "GROUND_LABEL",
    "ACTUATIONS",
    "TABLE_COLUMNS",
    "new_axes",
    "plot_best_cot",
    "plot_cot_vs_speed",
    "plot_kzz_vs_speed",
    "plot_snapshots",
    "plot_stance_leg_poses",
    "robot_outline",
    "save_figure",
]

TABLE_COLUMNS: tuple[str, ...] = (
    "gait",
    "actuation",
    "speed",
    "clearance",
    "status",
    "cot",
    "kzz_mean",
    "kzz_min",
    "kzz_max",
)
GAITS: tuple[str, ...] = ("walk", "run")
ACTUATIONS: tuple[str, ...] = ("rigid", "soft")
CONVERGED_STATUSES: tuple[str, ...] = ("optimal", "acceptable")
#: label of the ground line of robot drawings (the underscore keeps it out of legends)
GROUND_LABEL = "_ground"
_CASE_COLOURS = {
    ("walk", "rigid"): "tab:blue",
    ("walk", "soft"): "tab:green",
    ("run", "rigid"): "tab:red",
    ("run", "soft"): "tab:orange",
}


# --------------------------------------------------------------------------------------------
# figure plumbing


def new_axes(figsize: tuple[float, float] = (6.0, 4.0), ncols: int = 1) -> Any:
    """A new figure on an Agg canvas; returns one Axes (ncols == 1) or an array of Axes."""
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, ncols, squeeze=False)[0]
    return axes[0] if ncols == 1 else axes


def save_figure(fig: Figure, path: str | os.PathLike, formats: Sequence[str] = ("png", "pdf")):
    """Write ``fig`` as ``<path without suffix>.<fmt>`` for each format; returns the paths.

    Args:
        fig: the figure (``ax.figure`` of an Axes returned by the plot functions).
        path: output path; its suffix, if any, is replaced by each format.
        formats: file formats understood by matplotlib (default PNG at 200 dpi and PDF).
    """
    base = Path(path)
    if base.suffix.lower().lstrip(".") in ("png", "pdf", "svg", "eps"):
        base = base.with_suffix("")
    if not base.parent.exists():
        raise VisualizationError(f"cannot save {base}: folder {base.parent} does not exist")
    out = []
    for fmt in formats:
        target = base.with_name(f"{base.name}.{fmt}")
        fig.savefig(target, format=fmt, dpi=200)
        out.append(target)
    return out


def _axes(ax: Axes | None, figsize: tuple[float, float] = (6.0, 4.0)) -> Axes:
    return new_axes(figsize) if ax is None else ax


# --------------------------------------------------------------------------------------------
# robot drawings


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
    ax = _axes(ax, (9.0, 3.0))
    poses = _interp_configs(robot, times, qs, n)
    model = robot.model
    data = model.createData()
    outlines = [robot_outline(robot, q) for q in poses]
    if spacing is None:
        widths = [np.ptp(np.vstack([p[0] for p in o])[:, 0]) if o else 0.0 for o in outlines] or [
            0.0
        ]
        spacing = 1.1 * max(widths)
        if spacing == 0.0:
            spacing = 0.5
    xs_all = []
    for k, (q, outline) in enumerate(zip(poses, outlines, strict=True)):
        shift = np.array([k * spacing, 0.0])
        if outline:
            polys = [p[0] + shift for p in outline]
            colours = [np.append(p[1][:3], alpha * p[1][3]) for p in outline]
            ax.add_collection(
                PolyCollection(polys, facecolors=colours, edgecolors="k", linewidths=0.4)
            )
            xs_all.append(np.vstack(polys))
        else:
            pin.forwardKinematics(model, data, q)
            segs = _skeleton_segments(model, data)
            if not segs:
                raise VisualizationError("the robot has no visual geometry and no joints to draw")
            pts = np.vstack([np.vstack([s, [np.nan, np.nan]]) for s in segs]) + shift
            ax.plot(pts[:, 0], pts[:, 1], "-o", color="k", lw=1.5, ms=2.5, alpha=alpha)
            xs_all.append(pts[np.isfinite(pts[:, 0])])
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


# --------------------------------------------------------------------------------------------
# study tables


def _rows(table: Any) -> list[dict[str, Any]]:
    if hasattr(table, "to_dict"):
        rows = table.to_dict("records")
    elif isinstance(table, Iterable):
        rows = [dict(r) for r in table]
    else:
        raise VisualizationError(
            f"table must be a pandas DataFrame or an iterable of mappings; got {type(table)}"
        )
    return rows


def _num(value: Any) -> float:
    if value is None or (isinstance(value, str) and value.strip() == ""):
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _select(
    table: Any, statuses: Sequence[str], need: Sequence[str], **equal: Any
) -> list[dict[str, Any]]:
    """Rows with a status in ``statuses``, the given column values, and finite ``need`` columns."""
    rows = _rows(table)
    if rows:
        missing = [c for c in ("status", *need, *equal) if c not in rows[0]]
        if missing:
            raise VisualizationError(
                f"table lacks column(s) {missing}; the schema is {list(TABLE_COLUMNS)}"
            )
    out = []
    for r in rows:
        if str(r["status"]) not in statuses:
            continue
        if any(str(r[k]) != str(v) for k, v in equal.items()):
            continue
        vals = {c: _num(r[c]) for c in need}
        if all(math.isfinite(v) for v in vals.values()):
            out.append({**r, **vals})
    return out


def _check_case(gait: str, actuation: str) -> None:
    if gait not in GAITS:
        raise VisualizationError(f"gait must be one of {GAITS}; got {gait!r}")
    if actuation not in ACTUATIONS:
        raise VisualizationError(f"actuation must be one of {ACTUATIONS}; got {actuation!r}")


def plot_cot_vs_speed(
    table: Any,
    gait: str,
    actuation: str,
    ax: Axes | None = None,
    statuses: Sequence[str] = CONVERGED_STATUSES,
) -> Axes:
    """CoT over forward speed, one curve per clearance f_h (paper Fig. 5).

    Args:
        table: study table (see the module schema).
        gait: ``"walk"`` or ``"run"``.
        actuation: ``"rigid"`` or ``"soft"``.
        ax: where to draw (None: a new figure).
        statuses: statuses counted as solved.

    Returns:
        The Axes, with one ``Line2D`` per clearance that has a solved case, sorted by clearance.
    """
    _check_case(gait, actuation)
    ax = _axes(ax)
    rows = _select(table, statuses, ("speed", "clearance", "cot"), gait=gait, actuation=actuation)
    if not rows:
        raise VisualizationError(f"no solved case of {actuation} {gait} in the table")
    clearances = sorted({r["clearance"] for r in rows})
    colours = matplotlib.colormaps["viridis"](np.linspace(0.0, 0.85, len(clearances)))
    for colour, fh in zip(colours, clearances, strict=True):
        pts = sorted((r["speed"], r["cot"]) for r in rows if r["clearance"] == fh)
        v, c = np.array(pts).T
        ax.plot(v, c, "-o", color=colour, ms=3.5, label=f"$f_h$ = {fh:g} m")
    ax.set_xlabel("forward speed v [m/s]")
    ax.set_ylabel("CoT [-]")
    ax.set_title(f"{actuation.capitalize()} {gait}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return ax


def _best_over_clearance(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """For each speed, the row of minimum CoT over clearance."""
    best: dict[float, dict[str, Any]] = {}
    for r in rows:
        v = r["speed"]
        if v not in best or r["cot"] < best[v]["cot"]:
            best[v] = r
    return [best[v] for v in sorted(best)]


def plot_best_cot(
    table: Any, ax: Axes | None = None, statuses: Sequence[str] = CONVERGED_STATUSES
) -> Axes:
    """Best CoT over clearance at each speed, one curve per (gait, actuation) (paper Fig. 6).

    Curves in the order rigid walk, soft walk, rigid run, soft run, for the cases present.
    """
    ax = _axes(ax)
    drawn = 0
    for gait in GAITS:
        for actuation in ACTUATIONS:
            rows = _select(
                table, statuses, ("speed", "clearance", "cot"), gait=gait, actuation=actuation
            )
            if not rows:
                continue
            best = _best_over_clearance(rows)
            v = [r["speed"] for r in best]
            c = [r["cot"] for r in best]
            ax.plot(
                v,
                c,
                "-o" if gait == "walk" else "--s",
                color=_CASE_COLOURS[(gait, actuation)],
                ms=3.5,
                label=f"{actuation.capitalize()} {gait.capitalize()}",
            )
            drawn += 1
    if drawn == 0:
        raise VisualizationError("no solved case in the table")
    ax.set_xlabel("forward speed v [m/s]")
    ax.set_ylabel("best CoT over $f_h$ [-]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return ax


def plot_kzz_vs_speed(
    records: Any,
    ax: Axes | None = None,
    actuation: str = "soft",
    clearance: float | None = 0.01,
    gaits: Sequence[str] = GAITS,
    statuses: Sequence[str] = CONVERGED_STATUSES,
) -> Axes:
    """Vertical stiffness K_zz of the stance leg over speed (paper Fig. 7, eq. (15)).

    One curve of ``kzz_mean`` per gait, with a band from ``kzz_min`` to ``kzz_max``, on a
    logarithmic axis (walking and running differ by orders of magnitude in the paper).

    Args:
        records: study table (see the module schema).
        ax: where to draw (None: a new figure).
        actuation: actuation of the cases shown (K_zz is a property of the soft legs).
        clearance: f_h [m] of the cases shown (the paper uses 0.01 m); None takes at each speed
            the clearance of lowest CoT.
        gaits: gaits to draw, in order.
        statuses: statuses counted as solved.

    Returns:
        The Axes, with one ``Line2D`` and one band per gait that has data.
    """
    ax = _axes(ax)
    drawn = 0
    need = ("speed", "clearance", "cot", "kzz_mean", "kzz_min", "kzz_max")
    for gait in gaits:
        _check_case(gait, actuation)
        rows = _select(records, statuses, need, gait=gait, actuation=actuation)
        if clearance is None:
            rows = _best_over_clearance(rows)
        else:
            rows = sorted(
                (r for r in rows if abs(r["clearance"] - clearance) <= 1e-9),
                key=lambda r: r["speed"],
            )
        if not rows:
            continue
        v = np.array([r["speed"] for r in rows])
        mean = np.array([r["kzz_mean"] for r in rows])
        lo = np.array([r["kzz_min"] for r in rows])
        hi = np.array([r["kzz_max"] for r in rows])
        colour = _CASE_COLOURS[(gait, actuation)]
        ax.fill_between(v, lo, hi, color=colour, alpha=0.2, lw=0)
        ax.plot(v, mean, "-o", color=colour, ms=3.5, label=f"{gait}: mean, band min-max")
        drawn += 1
    if drawn == 0:
        which = "the best clearance" if clearance is None else f"f_h = {clearance} m"
        raise VisualizationError(f"no solved {actuation} case with K_zz data at {which}")
    ax.set_yscale("log")
    ax.set_xlabel("forward speed v [m/s]")
    ax.set_ylabel("$K_{zz}$ of the stance leg [N/m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    return ax
