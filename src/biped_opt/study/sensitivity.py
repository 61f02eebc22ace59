"""Sensitivity of a study's headline numbers to the modelling choices the paper does not state.

The headline numbers of :func:`~biped_opt.study.analysis.summarize` (walk-to-run speeds v_wr
rigid and soft, the rigid-to-soft speed v_RS, the largest walking saving of soft over rigid and
its speed, the converged rigid and soft running speeds) rest on choices of ours: the rigid rotor
inertia model (``rotor_inertia``), the joint and motor speed bound (``velocity_limit``; SoftLegs'
URDF: 10 rad/s), the shortest phase (``min_phase_fraction``, 0.08 of the half period) and the
length of the feet (``foot_length_scale``: the heel and toe offsets, i.e. the centre-of-pressure
range and the clearance points, scaled; the foot's inertia unchanged) and the ankle four-bar's
transmission ratio (``loop_lever_scale``: the foot lever scaled, SoftLegs' 1:1 parallelogram
becoming a 1:s transmission; :mod:`biped_opt.model.loop_levers`) and the spring-mode error
that caps the stiffness on a mesh (``resolution``, 1e-3 per collocation interval;
:attr:`~biped_opt.gaits.options.GaitOptions.resolution`).

:data:`VARIANTS` lists named variants, each a set of :class:`StudySettings` field overrides that
changes one choice from the default.  :func:`run_sensitivity` solves the same grid once per
variant with :func:`~biped_opt.study.runner.run_study` into ``<out>/variants/<name>/`` (each
folder is an ordinary study: it resumes, and an interrupted run loses no finished case), then
writes one table, a row per variant and the headline numbers as columns, the default's row
first: ``<out>/SENSITIVITY.md`` and ``<out>/sensitivity.json``.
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
from biped_opt.study.runner import run_study
from biped_opt.study.sensitivity_table import (
    COLUMNS,
    MISSING,
    NOT_IN_GRID,
    cot_by_case,
    grid_sentence,
    sensitivity_markdown,
    sensitivity_rows,
    unverified_by_case,
)
from biped_opt.study.settings import StudySettings
from biped_opt.study.table import Table

__all__ = ["COLUMNS", "MISSING", "NOT_IN_GRID", "VARIANTS", "VARIED_FIELDS", "Variant"]
__all__ += ["cot_by_case", "run_sensitivity", "select_variants", "sensitivity_markdown"]
__all__ += ["sensitivity_rows", "write_sensitivity"]

VARIANTS_DIR = "variants"
MARKDOWN_FILE = "SENSITIVITY.md"
JSON_FILE = "sensitivity.json"

#: The modelling choices a variant may override (the :class:`StudySettings` fields).
VARIED_FIELDS = (
    "rotor_inertia",
    "velocity_limit",
    "min_phase_fraction",
    "foot_length_scale",
    "loop_lever_scale",
    "resolution",
)


@dataclass(frozen=True)
class Variant:
    """One row of the sensitivity table: the default settings with one choice changed.

    Attributes:
        name: folder name under ``<out>/variants/`` and the row's name.
        label: what the row changes, in words (with units).
        overrides: :class:`StudySettings` fields and their values (empty for the default;
            ``velocity_limit`` in rad/s, ``min_phase_fraction`` a fraction of T_h,
            ``foot_length_scale`` and ``loop_lever_scale`` factors).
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
        "default",
        "link rotor model, URDF speed limit (SoftLegs 10 rad/s), phase 0.08, URDF feet, "
        "spring error 1e-3",
    ),
    Variant("armature", "rigid rotor inertia as joint armature", {"rotor_inertia": "armature"}),
    Variant("velocity-6", "joint and motor speed limit 6 rad/s", {"velocity_limit": 6.0}),
    Variant("velocity-15", "joint and motor speed limit 15 rad/s", {"velocity_limit": 15.0}),
    Variant("phase-0.02", "minimum phase fraction 0.02", {"min_phase_fraction": 0.02}),
    Variant("foot-0.8", "feet 0.8 times as long (heel and toe)", {"foot_length_scale": 0.8}),
    Variant("foot-1.2", "feet 1.2 times as long (heel and toe)", {"foot_length_scale": 1.2}),
    Variant("lever-0.8", "ankle four-bar foot lever 0.8 times as long", {"loop_lever_scale": 0.8}),
    Variant(
        "lever-1.25", "ankle four-bar foot lever 1.25 times as long", {"loop_lever_scale": 1.25}
    ),
    Variant(
        "springs-1e-2",
        "stiffness cap from a spring-mode error of 1e-2 per interval instead of 1e-3",
        {"resolution": 1e-2},
    ),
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
        (:func:`sensitivity_rows`), ``columns``, ``cot`` (:func:`cot_by_case`), ``unverified``
        (:func:`unverified_by_case`), ``folders`` and ``wall_time_s`` per variant [s].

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
    unverified = unverified_by_case(results)
    grid = grid_sentence(cases)
    common = _common_sentence(base)
    data = {
        "grid": grid,
        "common": common,
        "columns": [{"key": k, "heading": h} for k, h in COLUMNS],
        "rows": rows,
        "cot": cot,
        "unverified": unverified,
        "folders": {r["variant"]: f"{VARIANTS_DIR}/{r['variant']}" for r in rows},
        "wall_time_s": dict(times or {}),
    }
    out.mkdir(parents=True, exist_ok=True)
    text = json.dumps(data, indent=1, sort_keys=True, allow_nan=False) + "\n"
    atomic_write_bytes(out / JSON_FILE, text.encode("utf-8"))
    md = sensitivity_markdown(rows, grid, common, cot, unverified)
    atomic_write_bytes(out / MARKDOWN_FILE, md.encode("utf-8"))
    return data
