"""One study from several: :func:`merge_studies` (``biped-opt merge``).

A study solved in pieces (several machines, several ``--out`` folders, a grid finished later)
is merged into a new folder that is an ordinary study folder: ``settings.json``, ``grid.json``
(the merged cases), one record per case in ``cases/``, the solved gaits in ``results/``, and
the table, numbers, figures and report written by the same code as
:func:`~biped_opt.study.runner.run_study`.  Running ``biped-opt study --out MERGED`` with the
folder's settings then resumes it: the merged cases are skipped, the others are solved (without
grid options, the merged cases are the grid).

A source is

- a study folder (it has ``cases/`` and ``settings.json``): its records and result folders are
  copied; or
- a results table only (a ``summary.csv``, or a folder holding one but no ``cases/``), with the
  settings in the ``study.json`` beside it: each row becomes a record carrying the row's values
  and ``imported_from``; such a case has no gait in the merged folder (no warm start, no
  snapshot figure, nothing to play).

All sources must have the same solve settings, with one exception: the refinement order
(``refine_order``).  The merged folder takes the first source's; a record of another source
whose case that source refined in another order than the merged order gives it (``auto`` refines
a soft run on twice the intervals and every other gait degree first:
:func:`~biped_opt.gaits.refine.case_refine_order`) is left out, so that every merged record was
refined as the folder's settings say.  A case found in several sources keeps one record: the
one that counts (converged, re-simulation checks passed) with the lowest CoT, else the first
given.  ``merge.json`` in the new folder names each source, per duplicated case the record kept
and those not kept, and under ``left_out`` the records of another refinement order.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from biped_opt.errors import ProblemDefinitionError, ResultFileError
from biped_opt.gaits.refine import case_refine_order
from biped_opt.results.files import read_json
from biped_opt.study.analysis import usable
from biped_opt.study.case_files import CASES_DIR, case_path, write_record
from biped_opt.study.files import atomic_write_bytes, read_record
from biped_opt.study.gait_case import RESULTS_DIR
from biped_opt.study.grid import Case
from biped_opt.study.grid_file import write_grid_file
from biped_opt.study.settings import SETTINGS_FILE, StudySettings
from biped_opt.study.table import LEADING_COLUMNS, TRAILING_COLUMNS, Table, row_from_record

__all__ = ["MERGE_FILE", "MergeSource", "merge_studies", "read_source"]

#: The file of a merged folder that names its sources and the duplicated cases.
MERGE_FILE = "merge.json"

_SUMMARY = "summary.csv"
_STUDY = "study.json"


@dataclass
class MergeSource:
    """One source of a merge.

    Attributes:
        path: the folder or ``summary.csv`` given.
        label: its name in the merged folder's files (its path relative to that folder).
        kind: ``"folder"`` (case records and result folders) or ``"table"`` (rows only).
        settings: its solve settings.
        records: case id -> record (a table row's values for a ``"table"`` source).
        folder: the study folder holding ``results/`` (None for a table).
    """

    path: Path
    label: str
    kind: str
    settings: StudySettings
    records: dict[str, dict[str, Any]] = field(default_factory=dict)
    folder: Path | None = None


def _settings_from(path: Path, data: Any, origin: str) -> StudySettings:
    if not isinstance(data, Mapping):
        raise ResultFileError(f"{origin} holds no settings object; expected a study's settings")
    d = dict(data)
    for key in ("robot", "srdf"):  # portable settings: a file path relative to the folder
        value = d.get(key)
        if isinstance(value, str) and not os.path.isabs(value) and (path / value).exists():
            d[key] = str((path / value).resolve())
    try:
        return StudySettings.from_dict(d)
    except (TypeError, ValueError, ProblemDefinitionError) as exc:
        raise ResultFileError(f"{origin} holds settings this version cannot read: {exc}") from None


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ResultFileError(f"cannot read {path}: {exc}") from None


def _record_from_row(row: Mapping[str, Any], label: str) -> dict[str, Any]:
    """A case record holding a table row's values (the row's k_<joint> columns as stiffness)."""
    stiffness = {c[2:]: v for c, v in row.items() if c.startswith("k_") and v is not None}
    record: dict[str, Any] = {
        c: row.get(c) for c in (*LEADING_COLUMNS, *TRAILING_COLUMNS) if not c.startswith("kzz_")
    }
    record.update(
        stiffness=stiffness or None,
        kzz={s: row.get(f"kzz_{s}") for s in ("mean", "min", "max")},
        payload_file=None,
        imported_from=label,
    )
    return record


def read_source(path: str | os.PathLike, label: str | None = None) -> MergeSource:
    """Read one source of :func:`merge_studies` (see the module docstring).

    Raises:
        ResultFileError: the path is neither a study folder nor a results table, a table has
            no ``study.json`` with settings beside it, or a file cannot be read.
    """
    path = Path(path)
    label = label or str(path)
    if path.is_dir() and (path / CASES_DIR).is_dir():
        if not (path / SETTINGS_FILE).is_file():
            raise ResultFileError(
                f"{path} has cases/ but no {SETTINGS_FILE}: not a study folder written by "
                "biped-opt study"
            )
        settings = _settings_from(path, _read_json(path / SETTINGS_FILE), str(path / SETTINGS_FILE))
        records = {}
        for file in sorted((path / CASES_DIR).glob("*.json")):
            if file.name.startswith(".") or ".payload" in file.name:
                continue
            record = read_record(file)
            records[Case.from_dict(record).id] = record
        return MergeSource(path, label, "folder", settings, records, path)
    table_file = path / _SUMMARY if path.is_dir() else path
    if not table_file.is_file():
        raise ResultFileError(
            f"{path} is neither a study folder (with cases/ and {SETTINGS_FILE}) nor a results "
            f"table ({_SUMMARY})"
        )
    study_file = table_file.parent / _STUDY
    if not study_file.is_file():
        raise ResultFileError(
            f"the results table {table_file} has no {_STUDY} beside it: the settings its cases "
            "were solved with are unknown"
        )
    study = _read_json(study_file)
    settings = _settings_from(
        table_file.parent,
        study.get("settings") if isinstance(study, Mapping) else None,
        f"{study_file} ('settings')",
    )
    table = Table.from_csv(table_file)
    records = {r["case_id"]: _record_from_row(r, label) for r in table.rows}
    return MergeSource(path, label, "table", settings, records, None)


_ORDER = "refine_order"


def _check_same_settings(sources: Sequence[MergeSource]) -> StudySettings:
    """The first source's settings; every other source must have the same, the refinement
    order apart (:func:`_other_order`)."""
    first = sources[0]
    mine = {k: v for k, v in first.settings.to_dict().items() if k != _ORDER}
    for other in sources[1:]:
        theirs = {k: v for k, v in other.settings.to_dict().items() if k != _ORDER}
        if theirs != mine:
            diff = {k: (mine.get(k), theirs.get(k)) for k in mine if mine.get(k) != theirs.get(k)}
            raise ProblemDefinitionError(
                f"{other.path} was solved with other settings than {first.path} (setting: "
                f"(first, this one)) {diff}; only studies with the same settings merge"
            )
    return first.settings


def _other_order(
    source: MergeSource, record: Mapping[str, Any], settings: StudySettings
) -> dict[str, Any] | None:
    """Why ``record`` of ``source`` is left out of a folder with ``settings``: its case was
    refined in another order than the folder's order gives it (``None``: it was not, or
    nothing was refined)."""
    if not settings.refine:
        return None
    case = Case.from_dict(record)
    own = case_refine_order(source.settings.refine_order, case.gait, case.actuation)
    merged = case_refine_order(settings.refine_order, case.gait, case.actuation)
    if own is merged:
        return None
    return {
        "case_id": case.id,
        "source": source.label,
        "refined": own.value,
        "merged_order": merged.value,
        "reason": f"refined {own.value} first; the merged folder's order "
        f"{settings.refine_order.value!r} refines this case {merged.value} first",
    }


def _rank(record: Mapping[str, Any]) -> tuple[int, float]:
    """Sort key of duplicated records: those that count first, then the lower CoT."""
    row = row_from_record(record)
    cot = row.get("cot")
    return (0 if usable(row) else 1, float(cot) if usable(row) else 0.0)


def _label(path: Path, out: Path) -> str:
    """A source's name in the merged folder: its path relative to that folder."""
    return os.path.relpath(path.resolve(), out.resolve())


def _summary_of(source: MergeSource, record: Mapping[str, Any]) -> dict[str, Any]:
    return {"source": source.label, "status": record.get("status"), "cot": record.get("cot")}


def _check_out(out: Path) -> None:
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ProblemDefinitionError(
            f"{out} exists and is not an empty folder; merge into a new folder"
        )


def _mesh_verdict(result_json: Path) -> dict[str, bool]:
    """``{"mesh_independent": bool}`` from a saved gait's ``result.json`` when it holds the
    verdict of a mesh check, else ``{}``."""
    try:
        meta = read_json(result_json)
    except ResultFileError:
        return {}
    verdict = meta.get("mesh_independent")
    return {"mesh_independent": verdict} if isinstance(verdict, bool) else {}


def _copy_case(source: MergeSource, case_id: str, record: dict[str, Any], out: Path) -> None:
    record = dict(record)
    record["merged_from"] = source.label
    if source.folder is not None:
        results = source.folder / RESULTS_DIR / case_id
        pointer = source.folder / CASES_DIR / str(record.get("payload_file") or "")
        if record.get("payload_file") and pointer.is_file() and results.is_dir():
            shutil.copytree(results, out / RESULTS_DIR / case_id)
            shutil.copy2(pointer, out / CASES_DIR / pointer.name)
            if "mesh_independent" not in record:  # a record written before it held the verdict
                record.update(_mesh_verdict(results / "result.json"))
        else:
            record["payload_file"] = None
    write_record(case_path(out, Case.from_dict(record)), record)


def merge_studies(
    out_dir: str | os.PathLike, sources: Sequence[str | os.PathLike]
) -> dict[str, Any]:
    """Merge study folders and results tables into the new study folder ``out_dir``.

    Args:
        out_dir: a new (or empty) folder.
        sources: study folders and ``summary.csv`` files (see the module docstring), all of
            one robot and one set of solve settings.

    Returns:
        The content of the merged folder's ``study.json`` (as :func:`run_study` returns it),
        with ``merge``: the sources (path, kind, cases), the duplicated cases and the records
        left out for their refinement order (``left_out``).

    Raises:
        ProblemDefinitionError: no sources, ``out_dir`` not empty, sources with other settings
            (the refinement order apart) or of several robots.
        ResultFileError: a source that is neither kind, or unreadable.
    """
    from biped_opt.study.runner import write_outputs  # the runner imports the study modules

    t0 = time.perf_counter()
    if not sources:
        raise ProblemDefinitionError("merge needs at least one source (study folder or table)")
    out = Path(out_dir)
    _check_out(out)
    read = [read_source(s, _label(Path(s), out)) for s in sources]
    settings = _check_same_settings(read)
    kept: dict[str, tuple[MergeSource, dict[str, Any]]] = {}
    duplicates: dict[str, list[dict[str, Any]]] = {}
    left_out: list[dict[str, Any]] = []
    for source in read:
        for case_id, record in source.records.items():
            other_order = _other_order(source, record, settings)
            if other_order is not None:
                left_out.append(other_order)
                continue
            if case_id not in kept:
                kept[case_id] = (source, record)
                continue
            duplicates.setdefault(case_id, [_summary_of(*kept[case_id])])
            duplicates[case_id].append(_summary_of(source, record))
            if _rank(record) < _rank(kept[case_id][1]):
                kept[case_id] = (source, record)
    cases = [Case.from_dict(record) for _, record in kept.values()]
    if not cases:
        raise ProblemDefinitionError(f"the sources {[str(s) for s in sources]} hold no cases")
    (out / CASES_DIR).mkdir(parents=True, exist_ok=True)
    settings_text = json.dumps(settings.to_dict(), indent=1, sort_keys=True) + "\n"
    atomic_write_bytes(out / SETTINGS_FILE, settings_text.encode())
    write_grid_file(out, cases)
    for case_id, (source, record) in kept.items():
        _copy_case(source, case_id, record, out)
    merge = {
        "sources": [{"path": s.label, "kind": s.kind, "cases": len(s.records)} for s in read],
        "duplicates": [
            {"case_id": cid, "kept": kept[cid][0].label, "records": entries}
            for cid, entries in sorted(duplicates.items())
        ],
        "left_out": left_out,
    }
    atomic_write_bytes(out / MERGE_FILE, (json.dumps(merge, indent=1) + "\n").encode())
    table = Table.from_case_files(out, cases)
    table.to_csv(out / _SUMMARY)
    extra = {"merge": merge, "solved_this_run": 0}
    return write_outputs(out, cases, settings, table, t0, extra=extra)
