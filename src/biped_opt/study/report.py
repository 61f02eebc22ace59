"""Figures and the Markdown report of a gait study (``figures/`` and ``REPORT.md``).

:func:`make_figures` draws the paper's Figs. 4-8 from the results table and the saved gaits
(``results/<case id>/``), each only when its data exist, and says why it skipped the others.
:func:`write_report` sets the study's headline numbers beside the paper's (section 3.2:
v_wr = 0.44 m/s rigid and 0.38 m/s soft, v_RS = 0.15 m/s, soft walking saving 38 % of the CoT
at 0.55 m/s, rigid running solvable only for a subset of speeds), lists convergence and the
cases whose re-simulation drift shows that they are not dynamically consistent, and explains the
differences by the model's assumptions.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from biped_opt.study.analysis import Curve, best_cot, best_over_gaits
from biped_opt.study.table import Table, atomic_write_bytes, is_converged

__all__ = ["PAPER", "FIGURES", "make_figures", "write_report"]

#: The paper's headline numbers (section 3.2.1 and conclusions): speeds [m/s], saving [-].
PAPER: dict[str, float] = {
    "v_wr_rigid": 0.44,
    "v_wr_soft": 0.38,
    "v_rs": 0.15,
    "max_walk_saving": 0.38,
    "max_walk_saving_speed": 0.55,
}

#: Figure file stems (in ``figures/``) and what they show.
FIGURES: dict[str, str] = {
    "fig4_snapshots": "Fig. 4: snapshots of the best walking and the best running gait",
    "fig5_cot_walk": "Fig. 5: CoT vs speed per clearance f_h, rigid walk and soft walk",
    "fig6_best_cot": "Fig. 6: best CoT over f_h vs speed, the four cases",
    "fig7_kzz": "Fig. 7: stance-leg K_zz vs speed, soft walk and soft run",
    "fig8_stance_leg": "Fig. 8: stance-leg poses over the single support at several walking speeds",
}

_PREFERRED_CLEARANCE = 0.01  # [m], the paper's Fig. 7


def _default_intervals() -> str:
    from biped_opt.gaits.builder import GaitOptions
    from biped_opt.gaits.stride import Gait

    walk, run = (GaitOptions().phase_intervals(g) for g in (Gait.WALK, Gait.RUN))
    return f"gait defaults (walk {walk[0]} + {walk[1]}, run {run[0]} + {run[1]})"


def _figure(nrows: int, ncols: int, figsize: tuple[float, float]):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def _converged(rows: Sequence[Mapping[str, Any]], **equal: Any) -> list[Mapping[str, Any]]:
    out = []
    for r in rows:
        cot = r.get("cot")
        if (
            not is_converged(r.get("status"))
            or not isinstance(cot, float)
            or not math.isfinite(cot)
        ):
            continue
        if all(r.get(k) == v for k, v in equal.items()):
            out.append(r)
    return out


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


def _fig4(out, rows, robot):
    from biped_opt.study.runner import load_case_result
    from biped_opt.viz.figures import plot_snapshots, save_figure

    best = {}
    for gait in ("walk", "run"):
        cand = _converged(rows, gait=gait)
        if cand:
            best[gait] = min(cand, key=lambda r: (r["cot"], r["speed"]))
    if not best:
        return None, "no converged walking or running case"
    fig, axes = _figure(len(best), 1, (9.0, 3.0 * len(best)))
    for ax, (gait, row) in zip(axes[:, 0], best.items(), strict=True):
        result = load_case_result(out, row["case_id"])
        t, q = result.configurations()
        plot_snapshots(robot, t, q, ax=ax, n=8)
        ax.set_title(
            f"({'a' if gait == 'walk' else 'b'}) best {gait}: {row['actuation']}, "
            f"v = {row['speed']:g} m/s, f_h = {row['clearance']:g} m, CoT = {row['cot']:.3f}"
        )
    note = (
        None if len(best) == 2 else f"only {next(iter(best))}: the other gait has no converged case"
    )
    return save_figure(fig, out / "figures" / "fig4_snapshots"), note


def _fig5(out, rows):
    from biped_opt.viz.figures import plot_cot_vs_speed, save_figure

    present = [a for a in ("rigid", "soft") if _converged(rows, gait="walk", actuation=a)]
    if not present:
        return None, "no converged walking case (rigid or soft)"
    fig, axes = _figure(1, len(present), (5.0 * len(present), 3.8))
    for ax, act in zip(axes[0], present, strict=True):
        plot_cot_vs_speed(rows, "walk", act, ax=ax)
    note = None if len(present) == 2 else f"only {present[0]} walk: the other has no converged case"
    return save_figure(fig, out / "figures" / "fig5_cot_walk"), note


def _fig6(out, rows):
    from biped_opt.viz.figures import plot_best_cot, save_figure

    if not _converged(rows):
        return None, "no converged case"
    fig, axes = _figure(1, 1, (6.0, 4.0))
    plot_best_cot(rows, ax=axes[0, 0])
    missing = [
        f"{a} {g}"
        for g in ("walk", "run")
        for a in ("rigid", "soft")
        if not _converged(rows, gait=g, actuation=a)
    ]
    note = f"without {', '.join(missing)} (no converged case)" if missing else None
    return save_figure(fig, out / "figures" / "fig6_best_cot"), note


def _fig7(out, rows):
    from biped_opt.viz.figures import plot_kzz_vs_speed, save_figure

    soft = [
        r
        for r in _converged(rows, actuation="soft")
        if isinstance(r.get("kzz_mean"), float) and math.isfinite(r["kzz_mean"])
    ]
    if not soft:
        return None, "no converged soft case with K_zz (K_zz of eq. (15) needs SEA stiffness)"
    fh = _pick_clearance(soft)
    fig, axes = _figure(1, 1, (6.0, 4.0))
    ax = plot_kzz_vs_speed(rows, ax=axes[0, 0], actuation="soft", clearance=fh)
    ax.set_title(f"soft, $f_h$ = {fh:g} m")
    gaits = sorted({r["gait"] for r in soft if abs(r["clearance"] - fh) < 1e-9})
    notes = []
    if abs(fh - _PREFERRED_CLEARANCE) > 1e-9:
        notes.append(f"f_h = {fh:g} m (no soft case at 0.01 m)")
    if len(gaits) < 2:
        notes.append(
            f"only {gaits[0]}: no converged soft {'run' if gaits[0] == 'walk' else 'walk'}"
        )
    return save_figure(fig, out / "figures" / "fig7_kzz"), "; ".join(notes) or None


def _fig8(out, rows, robot):
    from biped_opt.viz.figures import plot_stance_leg_poses, save_figure

    made = _fig8_data(out, rows)
    if isinstance(made, str):
        return None, made
    trajectories, foot, act, fh = made
    fig, axes = _figure(1, len(trajectories), (2.6 * len(trajectories) + 0.5, 3.4))
    plot_stance_leg_poses(robot, trajectories, foot, axes=list(axes[0]), n=6)
    fig.suptitle(f"stance leg ({foot}) in single support, {act} walk, $f_h$ = {fh:g} m")
    note = None if len(trajectories) > 1 else "a single walking speed converged"
    return save_figure(fig, out / "figures" / "fig8_stance_leg"), note


def _fig8_data(out, rows):
    """(trajectories, foot, actuation, f_h) of up to four walking speeds, or why there are none."""
    from biped_opt.study.runner import load_case_result

    by_act = {a: _converged(rows, gait="walk", actuation=a) for a in ("soft", "rigid")}
    act = max(("soft", "rigid"), key=lambda a: len({r["speed"] for r in by_act[a]}))
    cand = by_act[act]
    if not cand:
        return "no converged walking case"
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
                entry["skipped"] = f"drawing failed: {type(exc).__name__}: {exc}"
            else:
                if files is None:
                    entry["skipped"] = note
                else:
                    entry["files"] = _rel(out, files)
                    entry["note"] = note
        info[stem] = entry
    return info


# ----------------------------------------------------------------------------------------------
# The report


def _fmt(x: Any, digits: int = 3, unit: str = "") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if isinstance(x, float):
        return f"{x:.{digits}g}{unit}"
    return f"{x}{unit}"


def _pct(x: Any) -> str:
    return "—" if x is None else f"{100.0 * x:.1f} %"


def _why_no_crossing(
    a: Curve, b: Curve, a_name: str, b_name: str, in_grid: frozenset[str] = frozenset()
) -> str:
    """Why :func:`~biped_opt.study.analysis.transition_speed` (b below a) gave None.

    ``in_grid``: the names (``"rigid walk"``, ``"rigid"``, ...) that have cases in the grid.
    """
    if len(a) == 0 or len(b) == 0:
        missing = [n for n, c in ((a_name, a), (b_name, b)) if len(c) == 0]
        absent = [n for n in missing if n not in in_grid]
        if absent:
            return f"{' and '.join(absent)} not in this grid"
        return f"no converged {' or '.join(missing)} case"
    lo, hi = max(a.speeds[0], b.speeds[0]), min(a.speeds[-1], b.speeds[-1])
    if not lo < hi:
        return (
            f"{a_name} ({a.speeds[0]:g}-{a.speeds[-1]:g} m/s) and {b_name} "
            f"({b.speeds[0]:g}-{b.speeds[-1]:g} m/s) converged on no common speed range"
        )
    v = np.union1d(a.speeds, b.speeds)
    v = v[(v >= lo) & (v <= hi)]
    d = np.interp(v, b.speeds, b.cot) - np.interp(v, a.speeds, a.cot)
    if np.all(d < 0):
        return f"{b_name} is cheaper than {a_name} at every common speed ({lo:g}-{hi:g} m/s)"
    return f"{b_name} is not cheaper than {a_name} at the top of the common range ({hi:g} m/s)"


def _headline_rows(study: Mapping[str, Any], table: Table) -> list[tuple[str, str, str, str]]:
    curves = best_cot(table)
    empty = Curve("")
    present = {(r["gait"], r["actuation"]) for r in table.rows}
    in_grid = frozenset([f"{a} {g}" for g, a in present] + [a for _, a in present])
    out = []
    for act, key in (("rigid", "v_wr_rigid"), ("soft", "v_wr_soft")):
        ours = study.get(key)
        note = (
            "linear interpolation of the crossing of the best-CoT curves"
            if ours is not None
            else _why_no_crossing(
                curves.get(("walk", act), empty),
                curves.get(("run", act), empty),
                f"{act} walk",
                f"{act} run",
                in_grid,
            )
        )
        out.append(
            (f"walk-to-run speed v_wr, {act}", _fmt(ours, 3, " m/s"), f"{PAPER[key]:g} m/s", note)
        )
    v_rs = study.get("v_rs")
    last = study.get("v_rs_last")
    note = (
        "best over gaits and f_h: the first speed at which soft drops below rigid"
        + (f" (soft below rigid for good from {last:.3f} m/s)" if last not in (None, v_rs) else "")
        if v_rs is not None
        else "soft already cheaper at the lowest common speed: v_RS at or below the grid"
        if study.get("soft_cheaper_at_lowest_speed")
        else _why_no_crossing(
            best_over_gaits(table, "rigid"),
            best_over_gaits(table, "soft"),
            "rigid",
            "soft",
            in_grid,
        )
    )
    out.append(("rigid-to-soft speed v_RS", _fmt(v_rs, 3, " m/s"), f"{PAPER['v_rs']:g} m/s", note))
    saving, at = study.get("max_walk_saving"), study.get("max_walk_saving_speed")
    note = (
        "1 - CoT_soft / CoT_rigid, best over f_h, at speeds where both walks converged"
        if saving is not None
        else (
            "needs rigid and soft walking converged at a common speed"
            if {"rigid walk", "soft walk"} <= in_grid
            else "needs rigid and soft walking; not both in this grid"
        )
    )
    out.append(
        (
            "max saving of soft over rigid walking",
            f"{_pct(saving)} at {_fmt(at, 3, ' m/s')}" if saving is not None else "—",
            f"{100 * PAPER['max_walk_saving']:.0f} % at {PAPER['max_walk_saving_speed']:g} m/s",
            note,
        )
    )
    for act in ("rigid", "soft"):
        tried = sorted(
            {r["speed"] for r in table.rows if r["gait"] == "run" and r["actuation"] == act}
        )
        got = study.get(f"{act}_run_speeds") or []
        if not tried:
            ours = "not in this grid"
        else:
            ours = f"{len(got)} of {len(tried)} speeds" + (
                f" ({', '.join(f'{v:g}' for v in got)} m/s)" if got else ""
            )
        paper = (
            "a limited subset of 0.1-1.0 m/s"
            if act == "rigid"
            else "a considerably wider set than rigid"
        )
        out.append((f"{act} running: converged speeds", ours, paper, ""))
    return out


_DIFFERENCES = """\
Our numbers come from a re-implementation whose model and transcription differ from the
paper's where the paper gives no value (see `robots/softlegs_description/README.md` and the
README section "Modelling choices").  Each item below can move the CoT curves and hence the
crossing speeds:

- **Invented foot and ankle geometry.**  The paper gives masses and segment lengths only.  The
  foot (0.11 m long, heel 0.035 m behind the hinge, sole 0.04 m below it), the four-bar ankle
  (a parallelogram with a 1:1 transmission) and the uniform-box inertias are our choices.  The
  foot length bounds the centre of pressure, and so the ankle torque usable for push-off within
  the ±6 N m limits.  The inertias shape the swing-leg cost, which dominates the CoT of a
  robot whose legs carry most of its mass.
- **Flat-foot landing.**  Feet land flat, the whole sole at once at x = L.  There is no
  heel strike and no roll-over.  The impact of eq. (5) then removes the whole normal velocity
  of the sole at once, which weighs on the CoT more at higher speeds and in running.
- **Friction 0.8, centre of pressure on the sole.**  The friction coefficient is our value.
  A lower one restricts push-off and landing forces, mostly in running.
- **Joint velocity limit 10 rad/s.**  The paper limits motor speed but gives no number.  Where
  this bound binds, rigid running in particular, it decides which speeds are feasible.
- **SEA stiffness cap from the mesh.**  k is bounded to [1, 500] N m/rad, one value per joint
  pair, and further capped so that the fastest spring mode of the free-floating robot is
  resolved by the collocation mesh (per-interval oscillation error <= 1e-3, omega h <= 1.41 for
  Radau degree 3).  A soft gait that would want stiffer springs gets the cap (the soft walks'
  hips and knees do on the default mesh), which changes the soft CoT and K_zz (Fig. 7) compared
  with the paper's.
- **Collocation mesh.**  Each phase has only a few Radau intervals (see the settings above).
  A coarse mesh changes the CoT by discretisation error, and in soft gaits it bounds the
  stiffness (previous item).  Transition speeds are interpolated linearly between the grid
  speeds, so their resolution is the grid step.
- **Stride law and clearance window.**  Eq. (14) is read dimensionless with the leg length of
  our model (0.34 m).  The clearance f_h holds over the middle of the swing (normalised time
  0.25-0.75), or from 0.25 to touchdown in running.
- **Local optima and continuation.**  IPOPT finds local optima.  Each case is warm-started from
  the last converged slower case of its chain, and from the default guess when that fails.
  A failed case may be solvable from another seed, and a converged case may lie on another
  branch than the paper's.  So "does not converge" is evidence that a gait is hard to reach,
  not a proof that it is infeasible.
"""


def _violation_lines(violations: Sequence[Mapping[str, Any]]) -> list[str]:
    if not violations:
        return ["None."]
    lines = [
        "| gait | actuation | speed [m/s] | f_h loose -> strict [m] | CoT loose | CoT strict "
        "| gap |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for v in violations:
        lines.append(
            f"| {v['gait']} | {v['actuation']} | {v['speed']:g} | {v['loose_clearance']:g} -> "
            f"{v['strict_clearance']:g} | {v['loose_cot']:.4g} | {v['strict_cot']:.4g} | "
            f"{_pct(v['gap'])} |"
        )
    return lines


def _multistart_lines(study: Mapping[str, Any]) -> list[str]:
    """The report section on the multi-start pass and the relaxation property of f_h."""
    ms = study.get("multistart")
    tol = study.get("relaxation_tolerance", 0.01)
    lines = ["", "## Multi-start and the relaxation check", ""]
    lines.append(
        "A looser clearance f_h is a relaxation of a stricter one, so at each gait, actuation "
        f"and speed the CoT cannot decrease with f_h; a stricter case cheaper by more than "
        f"{_pct(tol)} shows that the looser case found a local optimum only."
    )
    lines.append("")
    if ms is None:
        lines.append("The multi-start pass was not run (`biped-opt study --multistart`).")
    else:
        gains = (
            ""
            if ms.get("max_gain") is None
            else (f", by up to {_pct(ms['max_gain'])} (median {_pct(ms['median_gain'])})")
        )
        lines.append(
            f"Each case was solved again from cold and neighbour starts ({ms['starts_solved']} "
            f"starts over {ms['polished_cases']} cases).  Improved (a cheaper verified "
            f"optimum): {len(ms['improved_cases'])} cases{gains}.  Without a verified chain "
            f"result but with a verified start: {len(ms['rescued_cases'])} cases.  Each case "
            "record lists its starts (origin, status, CoT, verified, gain over the chain)."
        )
        lines += ["", "Violations of the continuation sweep's table:", ""]
        lines += _violation_lines(ms.get("violations_before") or [])
    after = "after the multi-start pass" if ms is not None else "of this table"
    lines += ["", f"Violations {after}:", ""]
    lines += _violation_lines(study.get("relaxation_violations") or [])
    repaired = study.get("relaxation_repaired") or []
    lines += [
        "",
        f"The headline numbers use the table with each CoT replaced by the lowest one at the "
        f"same or a stricter f_h (a stricter gait is feasible at a looser clearance): "
        f"{len(repaired)} values changed; the best CoT over f_h, and so the transition speeds "
        "and savings, are the same in both tables.",
    ]
    return lines


def write_report(
    out_dir: str | Path,
    study: Mapping[str, Any],
    table: Table,
    records: Mapping[str, Mapping[str, Any]],
) -> Path:
    """Write ``out_dir/REPORT.md``: our numbers beside the paper's, convergence, figures,
    differences explained by the model assumptions, cases that are not dynamically consistent.

    Args:
        out_dir: the study folder.
        study: the numbers of ``study.json`` (from :func:`biped_opt.study.runner.run_study`).
        table: the results table.
        records: case records by case id (for the verification drift).

    Returns:
        The path of ``REPORT.md``.
    """
    from biped_opt.study.runner import DRIFT_LIMIT

    out = Path(out_dir)
    grid = study.get("grid", {})
    settings = study.get("settings", {})
    n, n_ok = int(study.get("cases", len(table))), int(study.get("converged", 0))
    lines = [
        f"# Gait study: {grid.get('robot', '?')}",
        "",
        f"Written by `biped-opt study` on {time.strftime('%Y-%m-%d %H:%M:%S')}.",
        "",
        "## Grid and settings",
        "",
        f"- gaits: {', '.join(grid.get('gaits', []))}; actuations: "
        f"{', '.join(grid.get('actuations', []))}",
        f"- speeds [m/s]: {', '.join(f'{v:g}' for v in grid.get('speeds', []))}",
        f"- clearances f_h [m]: {', '.join(f'{v:g}' for v in grid.get('clearances', []))}",
        f"- collocation intervals: {settings.get('intervals') or _default_intervals()}"
        f", degree {settings.get('degree')}, IPOPT max_iter {settings.get('max_iter')}",
        f"- wall time of this run: {_fmt(study.get('wall_time_s'), 4, ' s')} "
        f"({study.get('solved_this_run', '?')} cases solved in it); sum of the case wall times "
        f"over all runs: {_fmt(study.get('case_wall_time_sum_s'), 4, ' s')}",
        "",
        "## Headline numbers beside the paper's",
        "",
        "CoT here is the paper's objective, eq. (7) of \"Analysis of series elasticity in "
        'locomotion of a planar bipedal robot": int ||u||^2 dt / (m g L) [N m s], the number '
        "the paper compares; the dimensionless mechanical CoT (positive actuator work / (m g L)) "
        "is shown beside it in the case table, for comparison with published values.",
        "",
        "| quantity | this study | paper | note |",
        "| --- | --- | --- | --- |",
    ]
    for q, ours, paper, note in _headline_rows(study, table):
        lines.append(f"| {q} | {ours} | {paper} | {note} |")
    lines += [
        "",
        f"**Converged: {n_ok} of {n} cases ({_pct(n_ok / n if n else None)}).**",
        "",
        "| gait | actuation | cases | converged |",
        "| --- | --- | --- | --- |",
    ]
    for g in ("walk", "run"):
        for a in ("rigid", "soft"):
            rows = [r for r in table.rows if r["gait"] == g and r["actuation"] == a]
            if rows:
                ok = sum(1 for r in rows if is_converged(r["status"]))
                lines.append(f"| {g} | {a} | {len(rows)} | {ok} |")
    saving = study.get("walk_saving") or []
    if saving:
        lines += ["", "Saving of soft over rigid walking (best over f_h):", ""]
        lines += ["| speed [m/s] | saving |", "| --- | --- |"]
        lines += [f"| {v:g} | {_pct(s)} |" for v, s in saving]

    lines += _multistart_lines(study)

    lines += [
        "",
        "## Cases",
        "",
        "| case | status | CoT eq. (7) [N m s] | mechanical CoT [-] | k [N m/rad] "
        "| K_zz mean [N/m] | iterations | solve time [s] | resim drift (local) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in table.rows:
        rec = records.get(r["case_id"], {})
        k = rec.get("stiffness")
        ks = (
            ", ".join(f"{name}: {val:.3g}" for name, val in k.items() if val is not None)
            if isinstance(k, Mapping)
            else "—"
        )
        lines.append(
            f"| {r['case_id']} | {r['status']} | {_fmt(r['cot'], 4)} | "
            f"{_fmt(r.get('mechanical_cot'), 3)} | {ks} | "
            f"{_fmt(r.get('kzz_mean'), 4)} | {_fmt(r.get('iterations'))} | "
            f"{_fmt(r.get('solve_time_s'), 3)} | {_fmt(rec.get('resim_drift_local'), 2)} |"
        )

    lines += ["", "## Figures", ""]
    for info in (study.get("figures") or {}).values():
        if "files" in info:
            files = ", ".join(f"[{Path(f).suffix[1:]}]({f})" for f in info["files"])
            note = f" — {info['note']}" if info.get("note") else ""
            lines.append(f"- {info['title']}: {files}{note}")
        else:
            lines.append(f"- {info['title']}: **skipped** ({info.get('skipped')})")

    lines += ["", "## Why our numbers differ from the paper's", "", _DIFFERENCES.rstrip()]

    lines += ["", "## Dynamic consistency", ""]
    bad = list(study.get("inconsistent_cases") or [])
    lines.append(
        f"Each converged gait is re-simulated interval by interval with numeric Pinocchio; a "
        f"local drift `resim_drift_local` above {DRIFT_LIMIT:g} means that the collocated "
        "trajectory does not satisfy the dynamics between its collocation points."
    )
    lines.append("")
    if bad:
        lines.append("Not dynamically consistent (treat their CoT with suspicion):")
        lines.append("")
        for cid in bad:
            rec = records.get(cid, {})
            lines.append(
                f"- {cid}: resim_drift_local {_fmt(rec.get('resim_drift_local'), 3)}, "
                f"fine_defect_max {_fmt(rec.get('fine_defect_max'), 3)}"
            )
    else:
        lines.append("No converged case exceeds the drift limit.")
    unverified = list(study.get("unverified_cases") or [])
    if unverified:
        lines += ["", f"Converged but not verified: {', '.join(unverified)}."]

    failed = [r for r in table.rows if not is_converged(r["status"])]
    lines += ["", "## Cases that did not converge", ""]
    if failed:
        lines += [f"- {r['case_id']}: `{r['status']}`" for r in failed]
    else:
        lines.append("None.")
    lines.append("")
    path = out / "REPORT.md"
    atomic_write_bytes(path, "\n".join(lines).encode("utf-8"))
    return path
