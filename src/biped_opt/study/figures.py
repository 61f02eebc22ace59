"""The paper's Figs. 4-8 of a gait study, drawn into ``figures/`` (PNG and PDF).

:func:`make_figures` draws them from the results table and the saved gaits
(``results/<case id>/``), each only when its data exist, and says why it skipped the others.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from biped_opt.study.analysis import usable
from biped_opt.study.gait_case import load_case_result, result_dir
from biped_opt.study.table import Table
from biped_opt.viz.figures import (
    plot_best_cot,
    plot_cot_vs_speed,
    plot_kzz_vs_speed,
    plot_snapshots,
    plot_stance_leg_poses,
    save_figure,
)
from biped_opt.vocabulary import Actuation, Gait

__all__ = ["FIGURES", "make_figures"]

#: Figure file stems (in ``figures/``) and what they show.
FIGURES: dict[str, str] = {
    "fig4_snapshots": "Fig. 4: snapshots of the best walking and the best running gait",
    "fig5_cot_walk": "Fig. 5: CoT vs speed per clearance f_h, rigid walk and soft walk",
    "fig6_best_cot": "Fig. 6: best CoT over f_h vs speed, the four cases",
    "fig7_kzz": "Fig. 7: stance-leg K_zz vs speed, soft walk and soft run",
    "fig8_stance_leg": "Fig. 8: stance-leg poses over the single support at several walking speeds",
}

_PREFERRED_CLEARANCE = 0.01  # [m], the paper's Fig. 7


def _figure(nrows: int, ncols: int, figsize: tuple[float, float]):
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def _converged(rows: Sequence[Mapping[str, Any]], **equal: Any) -> list[Mapping[str, Any]]:
    """The rows that count (:func:`~biped_opt.study.analysis.usable`) with the given fields."""
    return [r for r in rows if usable(r) and all(r.get(k) == v for k, v in equal.items())]


def _rel(out: Path, paths: Sequence[Path]) -> list[str]:
    return [str(Path(p).relative_to(out)) for p in paths]


def _pick_clearance(rows: Sequence[Mapping[str, Any]]) -> float | None:
    """0.01 m when present, otherwise the clearance with the most rows (lowest on ties)."""
    values = [r["clearance"] for r in rows]
    if not values:
        return None
    if any(abs(v - _PREFERRED_CLEARANCE) < 1e-9 for v in values):
        return _PREFERRED_CLEARANCE
    return min(set(values), key=lambda v: (-values.count(v), v))


def _with_gait(out: Path, rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The rows whose gait is saved in the folder (a merged table row may have none)."""
    return [r for r in rows if result_dir(out, r["case_id"]).is_dir()]


def _without_gait_note(out: Path, rows: Sequence[Mapping[str, Any]]) -> str | None:
    missing = len(rows) - len(_with_gait(out, rows))
    if not missing:
        return None
    return f"chosen among the cases with a saved gait ({missing} converged cases have none here)"


def _fig4(out, rows, robot):
    best = {}
    for gait in (Gait.WALK, Gait.RUN):
        cand = _with_gait(out, _converged(rows, gait=gait))
        if cand:
            best[gait] = min(cand, key=lambda r: (r["cot"], r["speed"]))
    if not best:
        return None, "no converged walking or running case with a saved gait"
    fig, axes = _figure(len(best), 1, (9.0, 3.0 * len(best)))
    for ax, (gait, row) in zip(axes[:, 0], best.items(), strict=True):
        result = load_case_result(out, row["case_id"])
        t, q = result.configurations()
        plot_snapshots(robot, t, q, ax=ax, n=8)
        ax.set_title(
            f"({'a' if gait is Gait.WALK else 'b'}) best {gait}: {row['actuation']}, "
            f"v = {row['speed']:g} m/s, f_h = {row['clearance']:g} m, CoT = {row['cot']:.3f}"
        )
    notes = [
        None if len(best) == 2 else f"only {next(iter(best))}: the other gait has no usable case",
        _without_gait_note(out, _converged(rows)),
    ]
    note = "; ".join(n for n in notes if n) or None
    return save_figure(fig, out / "figures" / "fig4_snapshots"), note


def _fig5(out, rows):
    present = [
        a
        for a in (Actuation.RIGID, Actuation.SOFT)
        if _converged(rows, gait=Gait.WALK, actuation=a)
    ]
    if not present:
        return None, "no converged walking case (rigid or soft)"
    fig, axes = _figure(1, len(present), (5.0 * len(present), 3.8))
    for ax, act in zip(axes[0], present, strict=True):
        plot_cot_vs_speed(rows, Gait.WALK, act, ax=ax)
    note = None if len(present) == 2 else f"only {present[0]} walk: the other has no converged case"
    return save_figure(fig, out / "figures" / "fig5_cot_walk"), note


def _fig6(out, rows):
    if not _converged(rows):
        return None, "no converged case"
    fig, axes = _figure(1, 1, (6.0, 4.0))
    plot_best_cot(rows, ax=axes[0, 0])
    missing = [
        f"{a} {g}"
        for g in (Gait.WALK, Gait.RUN)
        for a in (Actuation.RIGID, Actuation.SOFT)
        if not _converged(rows, gait=g, actuation=a)
    ]
    note = f"without {', '.join(missing)} (no converged case)" if missing else None
    return save_figure(fig, out / "figures" / "fig6_best_cot"), note


def _fig7(out, rows):
    soft = [
        r
        for r in _converged(rows, actuation=Actuation.SOFT)
        if isinstance(r.get("kzz_mean"), float) and math.isfinite(r["kzz_mean"])
    ]
    if not soft:
        return None, "no converged soft case with K_zz (K_zz of eq. (15) needs SEA stiffness)"
    fh = _pick_clearance(soft)
    fig, axes = _figure(1, 1, (6.0, 4.0))
    ax = plot_kzz_vs_speed(rows, ax=axes[0, 0], actuation=Actuation.SOFT, clearance=fh)
    ax.set_title(f"soft, $f_h$ = {fh:g} m")
    gaits = sorted({r["gait"] for r in soft if abs(r["clearance"] - fh) < 1e-9})
    notes = []
    if abs(fh - _PREFERRED_CLEARANCE) > 1e-9:
        notes.append(f"f_h = {fh:g} m (no soft case at 0.01 m)")
    if len(gaits) < 2:
        notes.append(
            f"only {gaits[0]}: no converged soft {'run' if gaits[0] == Gait.WALK else 'walk'}"
        )
    return save_figure(fig, out / "figures" / "fig7_kzz"), "; ".join(notes) or None


def _fig8(out, rows, robot):
    made = _fig8_data(out, rows)
    if isinstance(made, str):
        return None, made
    trajectories, foot, act, fh = made
    fig, axes = _figure(1, len(trajectories), (2.6 * len(trajectories) + 0.5, 3.4))
    plot_stance_leg_poses(robot, trajectories, foot, axes=list(axes[0]), n=6)
    fig.suptitle(f"stance leg ({foot}) in single support, {act} walk, $f_h$ = {fh:g} m")
    notes = [
        None if len(trajectories) > 1 else "a single walking speed converged",
        _without_gait_note(out, _converged(rows, gait=Gait.WALK, actuation=act)),
    ]
    note = "; ".join(n for n in notes if n) or None
    return save_figure(fig, out / "figures" / "fig8_stance_leg"), note


def _fig8_data(out, rows):
    """(trajectories, foot, actuation, f_h) of up to four walking speeds, or why there are none."""
    acts = (Actuation.SOFT, Actuation.RIGID)
    by_act = {a: _with_gait(out, _converged(rows, gait=Gait.WALK, actuation=a)) for a in acts}
    act = max(acts, key=lambda a: len({r["speed"] for r in by_act[a]}))
    cand = by_act[act]
    if not cand:
        return "no converged walking case with a saved gait"
    fh = _pick_clearance(cand)
    chosen = sorted((r for r in cand if abs(r["clearance"] - fh) < 1e-9), key=lambda r: r["speed"])
    if len(chosen) > 4:
        idx = np.unique(np.round(np.linspace(0, len(chosen) - 1, 4)).astype(int))
        chosen = [chosen[i] for i in idx]
    trajectories: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    foot = None
    for row in chosen:
        result = load_case_result(out, row["case_id"])
        phase = result.meta["phases"][0]
        if len(phase["contacts"]) != 1:
            continue
        foot = foot or phase["contacts"][0]
        t = np.linspace(phase["start"], phase["end"], 40)
        trajectories[f"v = {row['speed']:g} m/s"] = (t, result.sample(t)["q"])
    if not trajectories:
        return "the walking results have no single-support phase"
    return trajectories, foot, act, fh


def make_figures(
    out_dir: str | Path,
    table: Table,
    records: Mapping[str, Mapping[str, Any]] | None = None,
    robot: Any = None,
    robot_error: str | None = None,
) -> dict[str, dict[str, Any]]:
    """Draw Figs. 4-8 into ``out_dir/figures/`` (PNG and PDF), each when its data exist.

    Args:
        out_dir: the study folder (the gaits are read from ``results/<case id>/``).
        table: the results table.
        records: case records by id (unused by the figures; kept for symmetry with the report).
        robot: the loaded robot (Figs. 4 and 8 draw it); None skips those two.
        robot_error: why ``robot`` is None, for the skip message.

    Returns:
        ``{stem: {"title", "files": [relative paths], "note"}}`` for drawn figures and
        ``{stem: {"title", "skipped": reason}}`` for the others.  A figure that fails to draw
        is reported as skipped with the error; it does not stop the others.
    """
    del records
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    rows = table.rows
    no_robot = robot_error or "no robot given to draw"
    makers = {
        "fig4_snapshots": (lambda: _fig4(out, rows, robot)) if robot is not None else None,
        "fig5_cot_walk": lambda: _fig5(out, rows),
        "fig6_best_cot": lambda: _fig6(out, rows),
        "fig7_kzz": lambda: _fig7(out, rows),
        "fig8_stance_leg": (lambda: _fig8(out, rows, robot)) if robot is not None else None,
    }
    info: dict[str, dict[str, Any]] = {}
    for stem, maker in makers.items():
        entry: dict[str, Any] = {"title": FIGURES[stem]}
        if maker is None:
            entry["skipped"] = no_robot
        else:
            try:
                files, note = maker()
            except Exception as exc:  # noqa: BLE001 - one figure must not stop the report
                message = str(exc).replace(f"{out.resolve()}/", "").replace(f"{out}/", "")
                entry["skipped"] = f"drawing failed: {type(exc).__name__}: {message}"
            else:
                if files is None:
                    entry["skipped"] = note
                else:
                    entry["files"] = _rel(out, files)
                    entry["note"] = note
        info[stem] = entry
    return info
