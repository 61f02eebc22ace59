"""The Markdown report of a gait study (``REPORT.md``).

:func:`write_report` sets the study's headline numbers beside the paper's
(:mod:`biped_opt.study.headline`), judges the paper's conclusions on the study
(:mod:`biped_opt.study.conclusions`), lists convergence, the figures
(:mod:`biped_opt.study.figures`) and the cases whose re-simulation drift shows that they are
not dynamically consistent, and explains the differences by the model's assumptions.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from biped_opt.gaits.builder import GaitOptions
from biped_opt.results.verification import DRIFT_LIMIT, LOOP_GAP_LIMIT
from biped_opt.study.analysis import usable
from biped_opt.study.conclusions import conclusions
from biped_opt.study.figures import FIGURES, make_figures
from biped_opt.study.files import atomic_write_bytes
from biped_opt.study.headline import PAPER, fmt, headline_rows, pct
from biped_opt.study.table import Table
from biped_opt.vocabulary import Actuation, Gait, Status, is_converged

__all__ = ["FIGURES", "PAPER", "make_figures", "write_report"]

Lines = list[str]


def _default_intervals() -> str:
    walk, run = (GaitOptions().phase_intervals(g) for g in (Gait.WALK, Gait.RUN))
    return f"gait defaults (walk {walk[0]} + {walk[1]}, run {run[0]} + {run[1]})"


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
- **Collocation mesh.**  A coarse mesh changes the CoT by discretisation error, and in soft
  gaits it bounds the stiffness (previous item); see the settings above for how the meshes of
  this study were chosen.  Transition speeds are interpolated linearly between the grid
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
            f"{pct(v['gap'])} |"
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
        f"{pct(tol)} shows that the looser case found a local optimum only."
    )
    lines.append("")
    if ms is None:
        lines.append("The multi-start pass was not run (`biped-opt study --multistart`).")
    else:
        gains = (
            ""
            if ms.get("max_gain") is None
            else (f", by up to {pct(ms['max_gain'])} (median {pct(ms['median_gain'])})")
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
    changed = f"{len(repaired)} value{'' if len(repaired) == 1 else 's'} changed"
    lines += [
        "",
        f"The headline numbers use the table with each CoT replaced by the lowest one at the "
        f"same or a stricter f_h (a stricter gait is feasible at a looser clearance): "
        f"{changed}; the best CoT over f_h, and so the transition speeds and savings, are "
        "the same in both tables.",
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
    lines = _grid_section(study)
    lines += _headline_section(study, table)
    lines += _conclusions_section(table)
    lines += _multistart_lines(study)
    lines += _cases_section(table, records)
    lines += _figures_section(study)
    lines += ["", "## Why our numbers differ from the paper's", "", _DIFFERENCES.rstrip()]
    lines += _consistency_section(study, records)
    lines += _failed_section(table)
    lines.append("")
    path = Path(out_dir) / "REPORT.md"
    atomic_write_bytes(path, "\n".join(lines).encode("utf-8"))
    return path


def _grid_section(study: Mapping[str, Any]) -> Lines:
    grid = study.get("grid", {})
    settings = study.get("settings", {})
    return [
        f"# Gait study: {grid.get('robot', '?')}",
        "",
        f"Written by `biped-opt {'merge' if study.get('merge') else 'study'}` on "
        f"{time.strftime('%Y-%m-%d %H:%M:%S')}.",
        "",
        "## Grid and settings",
        "",
        f"- gaits: {', '.join(grid.get('gaits', []))}; actuations: "
        f"{', '.join(grid.get('actuations', []))}",
        f"- speeds [m/s]: {', '.join(f'{v:g}' for v in grid.get('speeds', []))}",
        f"- clearances f_h [m]: {', '.join(f'{v:g}' for v in grid.get('clearances', []))}",
        f"- collocation intervals: {settings.get('intervals') or _default_intervals()}"
        f", degree {settings.get('degree')}, IPOPT max_iter {settings.get('max_iter')}",
        f"- mesh: {_mesh_policy(settings)}",
        f"- wall time of this run: {fmt(study.get('wall_time_s'), 4, ' s')} "
        f"({study.get('solved_this_run', '?')} cases solved in it); sum of the case wall times "
        f"over all runs: {fmt(study.get('case_wall_time_sum_s'), 4, ' s')}"
        + _untimed(study.get("cases_without_wall_time")),
        *_merge_lines(study.get("merge")),
    ]


def _untimed(count: Any) -> str:
    return f" ({count} cases without a recorded wall time)" if count else ""


def _merge_lines(merge: Mapping[str, Any] | None) -> Lines:
    """The sources of a merged folder (``biped-opt merge``), as items of the grid section."""
    if not merge:
        return []
    lines = ["- merged by `biped-opt merge` from:"]
    for s in merge.get("sources", []):
        what = (
            "a study folder (records and gaits)"
            if s.get("kind") == "folder"
            else "a results table (its rows; no gaits, so no warm starts or snapshots from them)"
        )
        n = s.get("cases")
        lines.append(f"  - `{s.get('path')}`: {n} case{'' if n == 1 else 's'}, {what}")
    dups = merge.get("duplicates") or []
    if dups:
        lines.append(
            f"  - {len(dups)} cases in several sources keep the record that counts with the "
            "lowest CoT (merge.json lists the others)"
        )
    left = merge.get("left_out") or []
    if left:
        names = ", ".join(f"`{e.get('case_id')}` ({e.get('source')})" for e in left)
        lines.append(
            f"  - {len(left)} record{'' if len(left) == 1 else 's'} left out, refined in "
            f"another order than this folder's: {names}"
        )
    return lines


def _mesh_policy(settings: Mapping[str, Any]) -> str:
    """How the study's meshes were chosen, from its settings (``refine``, ``mesh_check``)."""
    if not settings.get("refine", True):
        return "as given above for every case (no refinement)"
    order = settings.get("refine_order", "degree")  # older folders: degree first
    how = {
        "degree": "degree 5, then twice the intervals",
        "intervals": "twice the intervals at the given degree",
    }.get(
        order,
        "a soft run twice the intervals at the given degree, every other gait degree 5 "
        "first, then twice the intervals",
    )
    text = (
        f"the above is the first mesh; each case is refined ({how}) "
        "until no stiffness sits on a mesh cap, the local drift is <= 1e-3 and the loops close"
    )
    if settings.get("mesh_check"):
        text += (
            ", then until twice the intervals at the same degree change the CoT by < 1 % and "
            "every stiffness by < 5 % (mesh-checked)"
        )
    return text + "; the mesh of each case is in its record (`cases/<case id>.json`, `mesh`)"


def _headline_section(study: Mapping[str, Any], table: Table) -> Lines:
    n, n_ok = int(study.get("cases", len(table))), int(study.get("converged", 0))
    n_used = int(study.get("verified", n_ok))
    lines = [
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
    for q, ours, paper, note in headline_rows(study, table):
        lines.append(f"| {q} | {ours} | {paper} | {note} |")
    lines += [
        "",
        f"**Converged: {n_ok} of {n} cases ({pct(n_ok / n if n else None)}); the numbers and "
        f"curves use the {n_used} of them that pass the re-simulation checks (drift <= "
        f"{DRIFT_LIMIT:g}, loop gap <= {LOOP_GAP_LIMIT:g} m).**  Mesh-independent: the cases "
        "whose mesh check passed, of those with a verdict (solved with the mesh check).",
        "",
        "| gait | actuation | cases | converged | of them acceptable | used | mesh-independent |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for g in (Gait.WALK, Gait.RUN):
        for a in (Actuation.RIGID, Actuation.SOFT):
            rows = [r for r in table.rows if r["gait"] == g and r["actuation"] == a]
            if rows:
                ok = sum(1 for r in rows if is_converged(r["status"]))
                used = sum(1 for r in rows if usable(r))
                acc = sum(1 for r in rows if r["status"] == Status.ACCEPTABLE)
                # a case solved without the mesh check, or a record that predates the
                # verdict, has none
                checked = [r for r in rows if r.get("mesh_independent") is not None]
                yes = sum(1 for r in checked if r["mesh_independent"])
                independent = f"{yes} of {len(checked)}" if checked else "—"
                if checked and len(checked) < len(rows):
                    independent += f" ({len(rows) - len(checked)} without a verdict)"
                lines.append(f"| {g} | {a} | {len(rows)} | {ok} | {acc} | {used} | {independent} |")
    saving = study.get("walk_saving") or []
    if saving:
        lines += ["", "Saving of soft over rigid walking (best over f_h):", ""]
        lines += ["| speed [m/s] | saving |", "| --- | --- |"]
        lines += [f"| {v:g} | {pct(s)} |" for v, s in saving]
    return lines


def _conclusions_section(table: Table) -> Lines:
    verdicts = conclusions(table)
    counts = {
        v: sum(1 for c in verdicts if c.verdict == v)
        for v in ("reproduced", "not reproduced", "open")
    }
    lines = [
        "",
        "## The paper's conclusions",
        "",
        f"{counts['reproduced']} reproduced, {counts['not reproduced']} not reproduced, "
        f"{counts['open']} open (the study lacks the cases they need), each by the rule beside it "
        "(`biped_opt.study.conclusions`); the causes of the differences are discussed below "
        '("Why our numbers differ from the paper\'s").',
        "",
        "| conclusion | paper | this study | verdict | rule |",
        "| --- | --- | --- | --- | --- |",
    ]
    lines += [f"| {c.claim} | {c.paper} | {c.ours} | {c.verdict} | {c.rule} |" for c in verdicts]
    return lines


def _cases_section(table: Table, records: Mapping[str, Mapping[str, Any]]) -> Lines:
    lines = [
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
        # a case that did not converge has no gait: its cost is that of the last iterate
        # (or of the start, when the solve never began), not a CoT
        cot = fmt(r["cot"], 4)
        if not is_converged(r["status"]):
            cot = "—" if r["cot"] is None else f"— (last iterate {fmt(r['cot'], 3)})"
        lines.append(
            f"| {r['case_id']} | {r['status']} | {cot} | "
            f"{fmt(r.get('mechanical_cot'), 3)} | {ks} | "
            f"{fmt(r.get('kzz_mean'), 4)} | {fmt(r.get('iterations'))} | "
            f"{fmt(r.get('solve_time_s'), 3)} | {fmt(rec.get('resim_drift_local'), 2)} |"
        )
    return lines


def _figures_section(study: Mapping[str, Any]) -> Lines:
    lines = ["", "## Figures", ""]
    for info in (study.get("figures") or {}).values():
        if "files" in info:
            files = ", ".join(f"[{Path(f).suffix[1:]}]({f})" for f in info["files"])
            note = f" — {info['note']}" if info.get("note") else ""
            lines.append(f"- {info['title']}: {files}{note}")
        else:
            lines.append(f"- {info['title']}: **skipped** ({info.get('skipped')})")
    return lines


def _consistency_section(study: Mapping[str, Any], records: Mapping[str, Mapping[str, Any]]):
    lines = ["", "## Dynamic consistency", ""]
    bad = list(study.get("inconsistent_cases") or [])
    lines.append(
        f"Each converged gait is re-simulated interval by interval with numeric Pinocchio; a "
        f"local drift `resim_drift_local` above {DRIFT_LIMIT:g} means that the collocated "
        "trajectory does not satisfy the dynamics between its collocation points."
    )
    lines.append("")
    if bad:
        lines.append(
            "Not dynamically consistent (left out of the headline numbers, curves and figures):"
        )
        lines.append("")
        for cid in bad:
            rec = records.get(cid, {})
            lines.append(
                f"- {cid}: resim_drift_local {fmt(rec.get('resim_drift_local'), 3)}, "
                f"fine_defect_max {fmt(rec.get('fine_defect_max'), 3)}"
            )
    else:
        lines.append("No converged case exceeds the drift limit.")
    unverified = list(study.get("unverified_cases") or [])
    if unverified:
        lines += ["", f"Converged but not verified: {', '.join(unverified)}."]
    return lines


def _failed_section(table: Table) -> Lines:
    failed = [r for r in table.rows if not is_converged(r["status"])]
    lines = ["", "## Cases that did not converge", ""]
    if failed:
        lines += [f"- {r['case_id']}: `{r['status']}`" for r in failed]
    else:
        lines.append("None.")
    return lines
