"""Figures: robot drawings from Pinocchio placements and the study plots, inspected on the Axes."""

from __future__ import annotations

import csv
import io
import itertools

import numpy as np
import pandas as pd
import pinocchio as pin
import pytest
from matplotlib.collections import PolyCollection

from biped_opt.model import load_robot
from biped_opt.viz import VisualizationError
from biped_opt.viz.figures import (
    GROUND_LABEL,
    plot_best_cot,
    plot_cot_vs_speed,
    plot_kzz_vs_speed,
    plot_snapshots,
    plot_stance_leg_poses,
    save_figure,
)

SPEEDS = (0.1, 0.2, 0.3, 0.4, 0.5)
CLEARANCES = (0.0, 0.01, 0.02, 0.03)


@pytest.fixture(scope="module")
def robot():
    return load_robot("softlegs")


def _gait(robot, t: np.ndarray, speed: float, period: float = 0.4) -> np.ndarray:
    q = np.tile(robot.q_reference(), (t.size, 1))
    q[:, 0] = speed * t
    q[:, 3] += 0.4 * np.sin(np.pi * t / period - 0.5 * np.pi)  # left hip
    q[:, 4] += 0.3 * speed * np.sin(np.pi * t / period)  # left knee bends more when faster
    q[:, 8] -= 0.4 * np.sin(np.pi * t / period - 0.5 * np.pi)
    return q


def _curves(ax):
    return [line for line in ax.lines if line.get_label() != GROUND_LABEL]


def _check_files(ax, tmp_path, name):
    paths = save_figure(ax.figure, tmp_path / name)
    assert [p.suffix for p in paths] == [".png", ".pdf"]
    png, pdf = (p.read_bytes() for p in paths)
    assert png.startswith(b"\x89PNG") and len(png) > 2000
    assert pdf.startswith(b"%PDF") and len(pdf) > 1000


def test_snapshots_draw_every_visual_box_where_pinocchio_places_it(robot, tmp_path):
    t = np.linspace(0.0, 0.4, 9)  # the 5 snapshot instants are samples
    q = _gait(robot, t, 0.4)
    ax = plot_snapshots(robot, t, q, n=5, spacing=0.5)
    collections = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(collections) == 5
    ngeoms = robot.visual_model.ngeoms
    data, gdata = robot.model.createData(), pin.GeometryData(robot.visual_model)
    names = [g.name for g in robot.visual_model.geometryObjects]
    for k, (coll, tk) in enumerate(zip(collections, np.linspace(0.0, 0.4, 5), strict=True)):
        paths = coll.get_paths()
        assert len(paths) == ngeoms
        qk = _gait(robot, np.array([tk]), 0.4)[0]
        pin.forwardKinematics(robot.model, data, qk)
        pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
        # every box projects to a polygon whose x-z extent is that of its 8 corners, shifted
        extents = []
        for g, geom in enumerate(robot.visual_model.geometryObjects):
            h = geom.geometry.halfSide
            corners = np.array(list(itertools.product(*[(-v, v) for v in h])))
            w = corners @ gdata.oMg[g].rotation.T + gdata.oMg[g].translation
            extents.append((w[:, [0, 2]].min(axis=0), w[:, [0, 2]].max(axis=0), w[:, 1].mean()))
        drawn = [(p.vertices.min(axis=0), p.vertices.max(axis=0)) for p in paths]
        order = sorted(range(ngeoms), key=lambda g: -extents[g][2])  # far to near
        for (dlo, dhi), g in zip(drawn, order, strict=True):
            lo, hi, _ = extents[g]
            assert np.allclose(dlo, lo + [0.5 * k, 0.0], atol=1e-9), names[g]
            assert np.allclose(dhi, hi + [0.5 * k, 0.0], atol=1e-9), names[g]
    assert [line.get_label() for line in ax.lines] == [GROUND_LABEL]
    _check_files(ax, tmp_path, "snapshots.png")


def test_stance_leg_poses_follow_the_leg_chain(robot, tmp_path):
    model = robot.model
    trajectories = {}
    for v in (0.2, 0.4, 0.6):
        t = np.linspace(0.0, 0.3, 9)
        trajectories[f"v = {v} m/s"] = (t, _gait(robot, t, v, 0.3))
    axes = plot_stance_leg_poses(robot, trajectories, foot="left", n=4)
    assert len(axes) == 3
    data = model.createData()
    hip = model.getJointId("left_hip")
    sole = model.getFrameId("left_sole")
    for ax, (label, (t, q)) in zip(axes, trajectories.items(), strict=True):
        assert ax.get_title() == label
        lines = _curves(ax)
        assert len(lines) == 4
        x0 = None
        for line, tk in zip(lines, np.linspace(t[0], t[-1], 4), strict=True):
            qk = np.array([np.interp(tk, t, q[:, i]) for i in range(model.nq)])
            pin.forwardKinematics(model, data, qk)
            pin.updateFramePlacements(model, data)
            x, z = line.get_xdata(), line.get_ydata()
            assert len(x) == 4  # sole, ankle hinge, knee, hip
            if x0 is None:
                x0 = data.oMf[sole].translation[0]
            assert np.allclose([x[0], z[0]], data.oMf[sole].translation[[0, 2]] - [x0, 0.0])
            assert np.allclose([x[-1], z[-1]], data.oMi[hip].translation[[0, 2]] - [x0, 0.0])
    _check_files(axes[0], tmp_path, "stance_legs")
    with pytest.raises(VisualizationError, match="unknown foot"):
        plot_stance_leg_poses(robot, trajectories, foot="tail")


def _table(seed: int = 1) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    for gait, act, v, fh in itertools.product(
        ("walk", "run"), ("rigid", "soft"), SPEEDS, CLEARANCES
    ):
        status = "optimal" if rng.uniform() > 0.15 else "failed"
        if gait == "run" and act == "rigid" and v > 0.3:
            status = "infeasible"  # rigid running cannot reach high speeds
        rows.append(
            {
                "gait": gait,
                "actuation": act,
                "speed": v,
                "clearance": fh,
                "status": status,
                "cot": rng.uniform(0.1, 2.0) if status == "optimal" else np.nan,
                "kzz_mean": 10 ** rng.uniform(3, 5),
                "kzz_min": 500.0,
                "kzz_max": 2e5,
            }
        )
    return pd.DataFrame(rows)


def test_cot_vs_speed_has_one_curve_per_clearance_with_the_solved_points(tmp_path):
    table = _table()
    ax = plot_cot_vs_speed(table, "walk", "soft")
    lines = _curves(ax)
    assert len(lines) == len(CLEARANCES)
    solved = table[
        (table.gait == "walk") & (table.actuation == "soft") & (table.status == "optimal")
    ]
    for line, fh in zip(lines, CLEARANCES, strict=True):
        expected = solved[solved.clearance == fh].sort_values("speed")
        assert np.allclose(line.get_xdata(), expected.speed)
        assert np.allclose(line.get_ydata(), expected.cot)
        assert f"{fh:g}" in line.get_label()
    _check_files(ax, tmp_path, "cot_walk_soft")
    # the same table as CSV rows of strings (csv.DictReader) gives the same curves
    buf = io.StringIO()
    table.to_csv(buf, index=False)
    rows = list(csv.DictReader(io.StringIO(buf.getvalue())))
    again = _curves(plot_cot_vs_speed(rows, "walk", "soft"))
    for a, b in zip(lines, again, strict=True):
        assert np.allclose(a.get_ydata(), b.get_ydata())
    with pytest.raises(VisualizationError, match="gait must be one of"):
        plot_cot_vs_speed(table, "hop", "soft")


def test_best_cot_is_the_minimum_over_clearance_for_each_case(tmp_path):
    table = _table(2)
    ax = plot_best_cot(table)
    lines = _curves(ax)
    assert [line.get_label() for line in lines] == [
        "Rigid Walk",
        "Soft Walk",
        "Rigid Run",
        "Soft Run",
    ]
    best = table[table.status == "optimal"].groupby(["gait", "actuation", "speed"]).cot.min()
    for line in lines:
        act, gait = line.get_label().lower().split()
        expected = best.loc[(gait, act)].sort_index()
        assert np.allclose(line.get_xdata(), expected.index.to_numpy())
        assert np.allclose(line.get_ydata(), expected.to_numpy())
    assert max(lines[2].get_xdata()) <= 0.3  # rigid run: only the reachable speeds
    _check_files(ax, tmp_path, "best_cot")


def test_kzz_vs_speed_one_curve_and_band_per_gait(tmp_path):
    table = _table(3)
    table.loc[table.status != "optimal", ["kzz_mean", "kzz_min", "kzz_max"]] = np.nan
    ax = plot_kzz_vs_speed(table, clearance=0.01)
    lines = _curves(ax)
    assert len(lines) == 2 and ax.get_yscale() == "log"
    assert len(ax.collections) == 2  # min-max bands
    for line, gait in zip(lines, ("walk", "run"), strict=True):
        sel = table[
            (table.gait == gait)
            & (table.actuation == "soft")
            & (table.clearance == 0.01)
            & (table.status == "optimal")
        ].sort_values("speed")
        assert np.allclose(line.get_xdata(), sel.speed)
        assert np.allclose(line.get_ydata(), sel.kzz_mean)
    _check_files(ax, tmp_path, "kzz")
    with pytest.raises(VisualizationError, match="no solved soft case"):
        plot_kzz_vs_speed(table, clearance=0.5)
