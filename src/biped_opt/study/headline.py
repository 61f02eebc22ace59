"""The headline table of a study's report: its numbers beside the paper's (section 3.2).

The paper: v_wr = 0.44 m/s rigid and 0.38 m/s soft, v_RS = 0.15 m/s, soft walking saving 38 %
of the CoT at 0.55 m/s, rigid running solvable only for a subset of speeds.  Where the study
has no value, the note says why.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from biped_opt.study.analysis import Curve, best_cot, best_over_gaits
from biped_opt.study.table import Table
from biped_opt.vocabulary import Actuation, Gait

__all__ = ["PAPER", "fmt", "headline_rows", "pct"]

#: The paper's headline numbers (section 3.2.1 and conclusions): speeds [m/s], saving [-].
PAPER: dict[str, float] = {
    "v_wr_rigid": 0.44,
    "v_wr_soft": 0.38,
    "v_rs": 0.15,
    "max_walk_saving": 0.38,
    "max_walk_saving_speed": 0.55,
}

Row = tuple[str, str, str, str]


def fmt(x: Any, digits: int = 3, unit: str = "") -> str:
    """A number with ``digits`` significant digits and its unit; "—" when missing."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if isinstance(x, float):
        return f"{x:.{digits}g}{unit}"
    return f"{x}{unit}"


def pct(x: Any) -> str:
    """A fraction as a percentage; "—" when missing."""
    return "—" if x is None else f"{100.0 * x:.1f} %"


def _span(c: Curve) -> str:
    """The speed range of a curve, ``"lo-hi"`` or one speed."""
    lo, hi = c.speeds[0], c.speeds[-1]
    return f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}"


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
            f"{a_name} ({_span(a)} m/s) and {b_name} ({_span(b)} m/s) converged on no common "
            "speed range"
        )
    v = np.union1d(a.speeds, b.speeds)
    v = v[(v >= lo) & (v <= hi)]
    d = np.interp(v, b.speeds, b.cot) - np.interp(v, a.speeds, a.cot)
    if np.all(d < 0):
        return f"{b_name} is cheaper than {a_name} at every common speed ({lo:g}-{hi:g} m/s)"
    return f"{b_name} is not cheaper than {a_name} at the top of the common range ({hi:g} m/s)"


def _walk_to_run_rows(study: Mapping[str, Any], table: Table, in_grid: frozenset[str]) -> list:
    curves = best_cot(table)
    empty = Curve("")
    out = []
    for act, key in ((Actuation.RIGID, "v_wr_rigid"), (Actuation.SOFT, "v_wr_soft")):
        ours = study.get(key)
        note = (
            "linear interpolation of the crossing of the best-CoT curves"
            if ours is not None
            else _why_no_crossing(
                curves.get((Gait.WALK, act), empty),
                curves.get((Gait.RUN, act), empty),
                f"{act} walk",
                f"{act} run",
                in_grid,
            )
        )
        out.append(
            (f"walk-to-run speed v_wr, {act}", fmt(ours, 3, " m/s"), f"{PAPER[key]:g} m/s", note)
        )
    return out


def _rigid_to_soft_row(study: Mapping[str, Any], table: Table, in_grid: frozenset[str]) -> Row:
    v_rs = study.get("v_rs")
    last = study.get("v_rs_last")
    note = (
        "best over gaits and f_h: the first speed at which soft drops below rigid"
        + (f" (soft below rigid for good from {last:.3f} m/s)" if last not in (None, v_rs) else "")
        if v_rs is not None
        else "soft already cheaper at the lowest common speed: v_RS at or below the grid"
        if study.get("soft_cheaper_at_lowest_speed")
        else _why_no_crossing(
            best_over_gaits(table, Actuation.RIGID),
            best_over_gaits(table, Actuation.SOFT),
            "rigid",
            "soft",
            in_grid,
        )
    )
    return ("rigid-to-soft speed v_RS", fmt(v_rs, 3, " m/s"), f"{PAPER['v_rs']:g} m/s", note)


def _saving_row(study: Mapping[str, Any], in_grid: frozenset[str]) -> Row:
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
    return (
        "max saving of soft over rigid walking",
        f"{pct(saving)} at {fmt(at, 3, ' m/s')}" if saving is not None else "—",
        f"{100 * PAPER['max_walk_saving']:.0f} % at {PAPER['max_walk_saving_speed']:g} m/s",
        note,
    )


def _running_rows(study: Mapping[str, Any], table: Table) -> list[Row]:
    out = []
    for act in (Actuation.RIGID, Actuation.SOFT):
        tried = sorted(
            {r["speed"] for r in table.rows if r["gait"] == Gait.RUN and r["actuation"] == act}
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
            if act is Actuation.RIGID
            else "a considerably wider set than rigid"
        )
        out.append((f"{act} running: converged speeds", ours, paper, ""))
    return out


def headline_rows(study: Mapping[str, Any], table: Table) -> list[Row]:
    """The rows ``(quantity, this study, paper, note)`` of the report's headline table."""
    present = {(r["gait"], r["actuation"]) for r in table.rows}
    in_grid = frozenset([f"{a} {g}" for g, a in present] + [str(a) for _, a in present])
    return [
        *_walk_to_run_rows(study, table, in_grid),
        _rigid_to_soft_row(study, table, in_grid),
        _saving_row(study, in_grid),
        *_running_rows(study, table),
    ]
