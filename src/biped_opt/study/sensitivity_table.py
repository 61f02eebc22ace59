"""The sensitivity table: one row per variant with the headline numbers as cells, and its
Markdown (:mod:`biped_opt.study.sensitivity` runs the variants and writes the files)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any, Protocol

from biped_opt.study.analysis import fails_verification
from biped_opt.study.grid import Case
from biped_opt.study.headline import fmt, headline_rows, pct
from biped_opt.study.table import Table
from biped_opt.vocabulary import Actuation, Gait, is_converged


class Variant(Protocol):
    """What a table row needs of a sensitivity variant
    (:class:`biped_opt.study.sensitivity.Variant`)."""

    @property
    def name(self) -> str: ...

    @property
    def label(self) -> str: ...

    @property
    def overrides(self) -> Mapping[str, Any]: ...


__all__ = [
    "COLUMNS",
    "MISSING",
    "NOT_IN_GRID",
    "cot_by_case",
    "grid_sentence",
    "sensitivity_markdown",
    "sensitivity_rows",
    "unverified_by_case",
]

NOT_IN_GRID = "not in grid"
MISSING = "—"

#: The table's columns after "variant": key and heading.
COLUMNS: tuple[tuple[str, str], ...] = (
    ("v_wr_rigid", "v_wr rigid [m/s]"),
    ("v_wr_soft", "v_wr soft [m/s]"),
    ("v_rs", "v_RS [m/s]"),
    ("max_walk_saving", "max walk saving (speed)"),
    ("rigid_run", "rigid run converged"),
    ("soft_run", "soft run converged"),
    ("converged", "converged cases"),
)

# The inputs a number needs: (gait, actuation) pairs; None: any gait.
_NEEDS: dict[str, tuple[tuple[str | None, str], ...]] = {
    "v_wr_rigid": ((Gait.WALK, Actuation.RIGID), (Gait.RUN, Actuation.RIGID)),
    "v_wr_soft": ((Gait.WALK, Actuation.SOFT), (Gait.RUN, Actuation.SOFT)),
    "v_rs": ((None, Actuation.RIGID), (None, Actuation.SOFT)),
    "max_walk_saving": ((Gait.WALK, Actuation.RIGID), (Gait.WALK, Actuation.SOFT)),
    "rigid_run": ((Gait.RUN, Actuation.RIGID),),
    "soft_run": ((Gait.RUN, Actuation.SOFT),),
    "converged": (),
}

# The headline_rows row (by index) that explains a missing number.
_HEADLINE_ROW = {"v_wr_rigid": 0, "v_wr_soft": 1, "v_rs": 2, "max_walk_saving": 3}


def _in_grid(key: str, rows: Sequence[Mapping[str, Any]]) -> bool:
    present = {(str(r["gait"]), str(r["actuation"])) for r in rows}
    return all(
        any(a == str(act) and (gait is None or g == str(gait)) for g, a in present)
        for gait, act in _NEEDS[key]
    )


def _running_cell(study: Mapping[str, Any], rows: Sequence[Mapping[str, Any]], act: str) -> str:
    tried = sorted(
        {float(r["speed"]) for r in rows if r["gait"] == Gait.RUN and r["actuation"] == act}
    )
    got = study.get(f"{act}_run_speeds") or []
    listed = f" ({', '.join(f'{v:g}' for v in got)})" if got and len(got) < len(tried) else ""
    return f"{len(got)} of {len(tried)}{listed}"


def _converged_cell(study: Mapping[str, Any], rows: Sequence[Mapping[str, Any]]) -> str:
    """``"<converged> of <cases>"``, with the count the numbers use when some fail the
    re-simulation checks."""
    converged = int(study.get("converged", 0))
    text = f"{converged} of {study.get('cases', len(rows))}"
    verified = study.get("verified")
    if verified is not None and int(verified) != converged:
        text += f" ({int(verified)} pass the re-simulation checks)"
    return text


def _cells(study: Mapping[str, Any], rows: Sequence[Mapping[str, Any]]) -> dict[str, str]:
    """The text of each column for one variant: its numbers, ``—`` or ``not in grid``."""
    v_rs = fmt(study.get("v_rs"), 3)
    if study.get("v_rs") is None and study.get("soft_cheaper_at_lowest_speed"):
        lowest = study.get("lowest_common_speed")
        if lowest is None:  # a study.json written before the field existed
            lowest = min(float(r["speed"]) for r in rows)
        v_rs = f"≤ {lowest:g} (soft cheaper at the lowest common speed)"
    saving = study.get("max_walk_saving")
    cells = {
        "v_wr_rigid": fmt(study.get("v_wr_rigid"), 3),
        "v_wr_soft": fmt(study.get("v_wr_soft"), 3),
        "v_rs": v_rs,
        "max_walk_saving": MISSING
        if saving is None
        else f"{pct(saving)} ({fmt(study.get('max_walk_saving_speed'), 3)} m/s)",
        "rigid_run": _running_cell(study, rows, Actuation.RIGID),
        "soft_run": _running_cell(study, rows, Actuation.SOFT),
        "converged": _converged_cell(study, rows),
    }
    return {k: (v if _in_grid(k, rows) else NOT_IN_GRID) for k, v in cells.items()}


def _notes(study: Mapping[str, Any], rows: Sequence[Mapping[str, Any]], cells: Mapping) -> dict:
    """Why each number in the grid is missing (the report's headline notes)."""
    explained = headline_rows(study, Table([dict(r) for r in rows]))
    return {
        key: explained[i][3]
        for key, i in _HEADLINE_ROW.items()
        if cells[key] == MISSING and i < len(explained)
    }


_NUMBERS = tuple(
    "v_wr_rigid v_wr_soft v_rs v_rs_last soft_cheaper_at_lowest_speed lowest_common_speed "
    "max_walk_saving "
    "max_walk_saving_speed walk_saving rigid_run_speeds soft_run_speeds cases converged "
    "verified".split()
)


def sensitivity_rows(
    results: Sequence[tuple[Variant, Mapping[str, Any], Sequence[Mapping[str, Any]]]],
) -> list[dict[str, Any]]:
    """One row per variant from (variant, study numbers, table rows), default first.

    ``study`` holds the keys of :func:`~biped_opt.study.analysis.summarize` (speeds [m/s],
    savings [-]); ``rows`` are the study's table rows (their gaits and actuations decide what is
    "not in grid").  Returns ``[{"variant", "label", "overrides", "cells": {column: text},
    "notes": {column: why missing}, "numbers": {summarize key: value}}, ...]``.
    """
    ordered = sorted(results, key=lambda r: r[0].name != "default")
    out = []
    for variant, study, rows in ordered:
        cells = _cells(study, rows)
        out.append(
            {
                "variant": variant.name,
                "label": variant.label,
                "overrides": dict(variant.overrides),
                "cells": cells,
                "notes": _notes(study, rows, cells),
                "numbers": {k: study.get(k) for k in _NUMBERS},
            }
        )
    return out


def cot_by_case(
    results: Sequence[tuple[Variant, Mapping[str, Any], Sequence[Mapping[str, Any]]]],
) -> dict[str, dict[str, float | None]]:
    """CoT [-] of every case (by case id, table order) in every variant (by name); None when
    the case did not converge (or is missing from that variant)."""
    out: dict[str, dict[str, float | None]] = {}
    rows = sorted(
        (r for _, _, table in results for r in table),
        key=lambda r: (r["gait"] != Gait.WALK, r["actuation"], r["clearance"], r["speed"]),
    )
    for row in rows:
        out.setdefault(str(row["case_id"]), {})
    for variant, _, table in results:
        by_id = {str(r["case_id"]): r for r in table}
        for cid in out:
            row = by_id.get(cid)
            usable = row is not None and is_converged(row.get("status")) and row.get("cot")
            out[cid][variant.name] = float(row["cot"]) if usable else None
    return out


def unverified_by_case(
    results: Sequence[tuple[Variant, Mapping[str, Any], Sequence[Mapping[str, Any]]]],
) -> dict[str, list[str]]:
    """The variants (by name) in which each converged case fails the re-simulation checks
    (:func:`~biped_opt.study.analysis.fails_verification`); cases that fail in none are left
    out."""
    out: dict[str, list[str]] = {}
    for variant, _, table in results:
        for row in table:
            if is_converged(row.get("status")) and fails_verification(row):
                out.setdefault(str(row["case_id"]), []).append(variant.name)
    return out


def _cot_lines(
    cot: Mapping[str, Mapping[str, float | None]],
    names: Sequence[str],
    unverified: Mapping[str, Sequence[str]],
) -> list[str]:
    if not cot:
        return []
    lines = [
        "",
        'CoT (eq. (7)) of each case; "—": not converged; "*": converged but fails the '
        "re-simulation checks (not used by the numbers above).",
        "",
        "| case | " + " | ".join(names) + " |",
        "|" + "---|" * (len(names) + 1),
    ]
    for cid, values in cot.items():
        bad = set(unverified.get(cid, ()))
        cells = [fmt(values.get(n), 3) + ("*" if n in bad else "") for n in names]
        lines.append(f"| {cid} | " + " | ".join(cells) + " |")
    return lines


def grid_sentence(cases: Sequence[Case]) -> str:
    def join(values: Iterable[Any]) -> str:
        return ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in values)

    speeds = {g: sorted({c.speed for c in cases if c.gait is g}) for g in Gait}
    parts = [f"{g.value} at {join(v)} m/s" for g, v in speeds.items() if v]
    acts = [a.value for a in Actuation if any(c.actuation is a for c in cases)]
    return (
        f"Grid: robot {cases[0].robot}; {'; '.join(parts)}; {' and '.join(acts)} actuation; "
        f"f_h = {join(sorted({c.clearance for c in cases}))} m ({len(cases)} cases per variant)."
    )


def sensitivity_markdown(
    rows: Sequence[Mapping[str, Any]],
    grid: str,
    common: str = "",
    cot: Mapping[str, Mapping[str, float | None]] | None = None,
    unverified: Mapping[str, Sequence[str]] | None = None,
) -> str:
    """The text of ``SENSITIVITY.md``: the grid, the table, then why numbers are missing.

    Args:
        rows: :func:`sensitivity_rows`.
        grid: the sentence stating the grid.
        common: a sentence on the settings shared by every row (may be empty).
        cot: :func:`cot_by_case` (None: no CoT table).
        unverified: :func:`unverified_by_case` (its CoTs are marked with ``*``).
    """
    head = ["variant", *(h for _, h in COLUMNS)]
    lines = [
        "# Sensitivity of the headline numbers to our modelling choices",
        "",
        f"{grid} Each row varies one choice from the default row (first); every other setting "
        f"is the same in all rows.{(' ' + common) if common else ''}  "
        f'"{MISSING}": the number cannot be computed from the converged cases (see the notes); '
        f'"{NOT_IN_GRID}": its cases are not in this grid.',
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for row in rows:
        cells = [f"**{row['variant']}**", *(row["cells"][k] for k, _ in COLUMNS)]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Variants:", ""]
    lines += [f"- **{r['variant']}**: {r['label']}" for r in rows]
    notes = [(r["variant"], k, n) for r in rows for k, n in r["notes"].items()]
    if notes:
        titles = dict(COLUMNS)
        lines += ["", "Missing numbers:", ""]
        lines += [f"- {v}, {titles[k]}: {n}" for v, k, n in notes]
    lines += _cot_lines(cot or {}, [r["variant"] for r in rows], unverified or {})
    lines += [
        "",
        "Each variant's full report: `variants/<variant>/REPORT.md`.",
    ]
    return "\n".join(lines) + "\n"
