"""Sensitivity of a study's headline numbers to the modelling choices the paper does not state.

The headline numbers of :func:`~biped_opt.study.analysis.summarize` (walk-to-run speeds v_wr
rigid and soft, the rigid-to-soft speed v_RS, the largest walking saving of soft over rigid and
its speed, the converged rigid and soft running speeds) rest on choices of ours: the rigid rotor
inertia model (``rotor_inertia``), the joint and motor speed bound (``velocity_limit``; SoftLegs'
URDF: 10 rad/s), the shortest phase (``min_phase_fraction``, 0.08 of the half period) and the
length of the feet (``foot_length_scale``: the heel and toe offsets, i.e. the centre-of-pressure
range and the clearance points, scaled; the foot's inertia unchanged).

:data:`VARIANTS` lists named variants, each a set of :class:`StudySettings` field overrides that
changes one choice from the default.  :func:`run_sensitivity` solves the same grid once per
variant with :func:`~biped_opt.study.runner.run_study` into ``<out>/variants/<name>/`` (each
folder is an ordinary study: it resumes, and an interrupted run loses no finished case), then
writes one table, a row per variant and the headline numbers as columns, the default's row
first: ``<out>/SENSITIVITY.md`` and ``<out>/sensitivity.json``.

Not varied here: the ankle four-bar ratio (it needs URDF variants of the linkage).
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from biped_opt.errors import ProblemDefinitionError
from biped_opt.study.files import atomic_write_bytes
from biped_opt.study.grid import Case
from biped_opt.study.headline import fmt, headline_rows, pct
from biped_opt.study.runner import run_study
from biped_opt.study.settings import StudySettings
from biped_opt.study.table import Table
from biped_opt.vocabulary import Actuation, Gait, is_converged

__all__ = ["COLUMNS", "VARIANTS", "Variant", "cot_by_case", "run_sensitivity", "select_variants"]
__all__ += ["sensitivity_markdown", "sensitivity_rows", "write_sensitivity"]

VARIANTS_DIR = "variants"
MARKDOWN_FILE = "SENSITIVITY.md"
JSON_FILE = "sensitivity.json"
NOT_IN_GRID = "not in grid"
MISSING = "—"

#: The modelling choices a variant may override (the :class:`StudySettings` fields).
VARIED_FIELDS = ("rotor_inertia", "velocity_limit", "min_phase_fraction", "foot_length_scale")


@dataclass(frozen=True)
class Variant:
    """One row of the sensitivity table: the default settings with one choice changed.

    Attributes:
        name: folder name under ``<out>/variants/`` and the row's name.
        label: what the row changes, in words (with units).
        overrides: :class:`StudySettings` fields and their values (empty for the default;
            ``velocity_limit`` in rad/s, ``min_phase_fraction`` a fraction of T_h,
            ``foot_length_scale`` a factor).
    """

    name: str
    label: str
    overrides: Mapping[str, Any] = field(default_factory=dict)

    def settings(self, base: StudySettings) -> StudySettings:
        """``base`` with the overrides applied (validated by :class:`StudySettings` and
        :class:`~biped_opt.gaits.options.GaitOptions`)."""
        unknown = sorted(set(self.overrides) - set(VARIED_FIELDS))
        if unknown:
            raise ProblemDefinitionError(
                f"variant {self.name!r} overrides {unknown}; a variant may change "
                f"{list(VARIED_FIELDS)} only"
            )
        settings = dataclasses.replace(base, **dict(self.overrides))
        settings.gait_options()  # raises on an invalid value
        return settings


VARIANTS: tuple[Variant, ...] = (
    Variant(
        "default", "link rotor model, URDF speed limit (SoftLegs 10 rad/s), phase 0.08, URDF feet"
    ),
    Variant("armature", "rigid rotor inertia as joint armature", {"rotor_inertia": "armature"}),
    Variant("velocity-6", "joint and motor speed limit 6 rad/s", {"velocity_limit": 6.0}),
    Variant("velocity-15", "joint and motor speed limit 15 rad/s", {"velocity_limit": 15.0}),
    Variant("phase-0.02", "minimum phase fraction 0.02", {"min_phase_fraction": 0.02}),
    Variant("foot-0.8", "feet 0.8 times as long (heel and toe)", {"foot_length_scale": 0.8}),
    Variant("foot-1.2", "feet 1.2 times as long (heel and toe)", {"foot_length_scale": 1.2}),
)
"""The variants, default first; each other one changes one choice of the default."""


def select_variants(names: Iterable[str] | None = None) -> list[Variant]:
    """The variants named ``names`` (None: all), in :data:`VARIANTS` order, default first.

    Raises:
        ProblemDefinitionError: an unknown name.
    """
    if names is None:
        return list(VARIANTS)
    wanted = list(dict.fromkeys(names))
    known = {v.name for v in VARIANTS}
    unknown = [n for n in wanted if n not in known]
    if unknown:
        raise ProblemDefinitionError(
            f"unknown sensitivity variant(s) {unknown}; valid: {[v.name for v in VARIANTS]}"
        )
    return [v for v in VARIANTS if v.name in wanted]


# ------------------------------------------------------------------------------------ table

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


def _cot_lines(cot: Mapping[str, Mapping[str, float | None]], names: Sequence[str]) -> list[str]:
    if not cot:
        return []
    lines = [
        "",
        'CoT (eq. (7)) of each case; "—": not converged.',
        "",
        "| case | " + " | ".join(names) + " |",
        "|" + "---|" * (len(names) + 1),
    ]
    for cid, values in cot.items():
        lines.append(f"| {cid} | " + " | ".join(fmt(values.get(n), 3) for n in names) + " |")
    return lines


def _grid_sentence(cases: Sequence[Case]) -> str:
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
) -> str:
    """The text of ``SENSITIVITY.md``: the grid, the table, then why numbers are missing.

    Args:
        rows: :func:`sensitivity_rows`.
        grid: the sentence stating the grid.
        common: a sentence on the settings shared by every row (may be empty).
        cot: :func:`cot_by_case` (None: no CoT table).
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
    lines += _cot_lines(cot or {}, [r["variant"] for r in rows])
    lines += [
        "",
        "Not varied: the ankle four-bar ratio (it needs URDF variants of the linkage).",
        "Each variant's full report: `variants/<variant>/REPORT.md`.",
    ]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------ runs


def _common_sentence(base: StudySettings) -> str:
    mesh = "the gait defaults" if base.intervals is None else f"intervals {base.intervals}"
    refine = "mesh refined for the springs" if base.refine else "no mesh refinement"
    return f"Mesh: {mesh}, degree {base.degree}, {refine}."


def run_sensitivity(
    out_dir: str | os.PathLike,
    cases: Iterable[Case],
    base: StudySettings | None = None,
    variants: Sequence[Variant] | None = None,
    **study_options: Any,
) -> dict[str, Any]:
    """Solve (or resume) the grid once per variant, then write the sensitivity table.

    Args:
        out_dir: output folder: ``variants/<name>/`` (one study folder each, see
            :func:`~biped_opt.study.runner.run_study`), ``SENSITIVITY.md``,
            ``sensitivity.json``.
        cases: the grid, solved the same for every variant.
        base: the default settings (default :class:`StudySettings`); each variant overrides
            one of its :data:`VARIED_FIELDS`, which must be at their defaults here.
        variants: the rows (default :data:`VARIANTS`); solved in this order.
        study_options: passed to :func:`run_study` (``workers``, ``progress``,
            ``retry_failed``, ``multistart``, ...).

    The table is rewritten after each variant, so it holds the finished variants' rows while
    the later ones solve.

    Returns:
        The content of ``sensitivity.json``: ``grid`` (sentence), ``rows``
        (:func:`sensitivity_rows`), ``columns``, ``folders`` and ``wall_time_s`` per variant [s].

    Raises:
        ProblemDefinitionError: ``base`` changes a varied choice, or an invalid variant.
    """
    base = base or StudySettings()
    defaults = StudySettings()
    changed = [f for f in VARIED_FIELDS if getattr(base, f) != getattr(defaults, f)]
    if changed:
        raise ProblemDefinitionError(
            f"the sensitivity study varies {list(VARIED_FIELDS)} itself; leave {changed} at "
            "their defaults in the base settings"
        )
    cases = list(dict.fromkeys(cases))
    variants = list(VARIANTS if variants is None else variants)
    out = Path(out_dir)
    settings = [v.settings(base) for v in variants]  # all validated before any solve
    results, times, data = [], {}, {}
    for variant, s in zip(variants, settings, strict=True):
        folder = out / VARIANTS_DIR / variant.name
        study = run_study(folder, cases, s, **study_options)
        results.append((variant, study, Table.from_csv(folder / "summary.csv").rows))
        times[variant.name] = study.get("wall_time_s")
        data = write_sensitivity(out, cases, base, results, times)  # the rows so far
    return data


def write_sensitivity(
    out: Path,
    cases: Sequence[Case],
    base: StudySettings,
    results: Sequence[tuple[Variant, Mapping[str, Any], Sequence[Mapping[str, Any]]]],
    times: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Write ``SENSITIVITY.md`` and ``sensitivity.json`` in ``out``; return the JSON content."""
    rows = sensitivity_rows(results)
    cot = cot_by_case(sorted(results, key=lambda r: r[0].name != "default"))
    grid = _grid_sentence(cases)
    common = _common_sentence(base)
    data = {
        "grid": grid,
        "common": common,
        "columns": [{"key": k, "heading": h} for k, h in COLUMNS],
        "rows": rows,
        "cot": cot,
        "folders": {r["variant"]: f"{VARIANTS_DIR}/{r['variant']}" for r in rows},
        "wall_time_s": dict(times or {}),
    }
    out.mkdir(parents=True, exist_ok=True)
    text = json.dumps(data, indent=1, sort_keys=True, allow_nan=False) + "\n"
    atomic_write_bytes(out / JSON_FILE, text.encode("utf-8"))
    md = sensitivity_markdown(rows, grid, common, cot)
    atomic_write_bytes(out / MARKDOWN_FILE, md.encode("utf-8"))
    return data
