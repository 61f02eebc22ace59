"""The results table of a study: one row per case, written as CSV (``summary.csv``).

Rows are built from the case records written by the sweep engine (``<out>/cases/<id>.json``).
A record is a JSON object with at least ``status``; the engine adds the case fields.  Fields read
here (all optional but ``status``):

- ``cot``: the cost of transport of the paper's eq. (7), ``int ||u||^2 dt / (m g L)`` [N m s];
- ``mechanical_cot``: the dimensionless mechanical cost of transport, positive actuator work
  / (m g L) [-] (:mod:`biped_opt.gaits.metrics`);
- ``stiffness``: joint stiffnesses [N m/rad], a list (names in ``joint_names``) or a mapping
  joint name -> value; ``None`` for rigid actuation.  Column ``k_<joint>`` (``k_<i>`` when a list
  comes without names);
- ``kzz`` = ``{"mean", "min", "max"}`` or flat ``kzz_mean``/``kzz_min``/``kzz_max``: statistics of
  the vertical Cartesian stiffness K_zz of the stance leg over the half cycle [N/m] (eq. (15));
- ``iterations``, ``solve_time_s`` [s];
- ``mesh_independent``: True / False when the case was mesh-checked (its CoT and stiffness
  within the tolerances of :mod:`biped_opt.gaits.refine` on twice the intervals), else empty.

The CSV is written with the standard :mod:`csv` module (numbers as ``repr`` of floats, so they
read back exactly; missing values as empty cells) and reads with ``pandas.read_csv``.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from biped_opt.errors import ResultFileError
from biped_opt.study.files import atomic_write_bytes, fsync_dir, read_record
from biped_opt.study.grid import ACTUATIONS, GAITS, Case
from biped_opt.vocabulary import Status, is_converged

__all__ = [
    "CONVERGED_STATUSES",
    "LEADING_COLUMNS",
    "TRAILING_COLUMNS",
    "Table",
    "atomic_write_bytes",
    "fsync_dir",
    "is_converged",
    "read_record",
    "row_from_record",
]

#: Solver statuses that count as a solution (those of :func:`biped_opt.vocabulary.is_converged`).
CONVERGED_STATUSES: frozenset[str] = frozenset(s.value for s in Status if s.converged)

LEADING_COLUMNS: tuple[str, ...] = (
    "case_id",
    "robot",
    "gait",
    "actuation",
    "speed",
    "clearance",
    "status",
    "cot",
    "mechanical_cot",
)
TRAILING_COLUMNS: tuple[str, ...] = (
    "kzz_mean",
    "kzz_min",
    "kzz_max",
    "iterations",
    "solve_time_s",
    "warm_start_from",
    "cold_retry",
    "resim_drift_local",
    "loop_gap",
    "mesh_independent",
)
_FLOAT_COLUMNS = {
    "speed",
    "clearance",
    "cot",
    "mechanical_cot",
    "kzz_mean",
    "kzz_min",
    "kzz_max",
    "solve_time_s",
    "resim_drift_local",
    "loop_gap",
}
_INT_COLUMNS = {"iterations"}
_BOOL_COLUMNS = {"cold_retry", "mesh_independent"}


def _float_or_none(x: Any) -> float | None:
    if x is None or isinstance(x, bool):
        return None
    try:
        value = float(x)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _int_or_none(x: Any) -> int | None:
    if x is None or isinstance(x, bool):
        return None
    try:
        return int(x)
    except (TypeError, ValueError):
        return None


def _stiffness_columns(record: Mapping[str, Any]) -> dict[str, float | None]:
    k = record.get("stiffness")
    if k is None:
        return {}
    if isinstance(k, Mapping):
        return {f"k_{name}": _float_or_none(v) for name, v in k.items()}
    values = list(k) if isinstance(k, Sequence) and not isinstance(k, str) else [k]
    names = record.get("joint_names") or record.get("joints")
    if not names or len(names) != len(values):
        names = [str(i) for i in range(len(values))]
    return {f"k_{name}": _float_or_none(v) for name, v in zip(names, values, strict=True)}


def _kzz(record: Mapping[str, Any]) -> dict[str, float | None]:
    stats = record.get("kzz")
    out = {}
    for stat in ("mean", "min", "max"):
        value = stats.get(stat) if isinstance(stats, Mapping) else None
        if value is None:
            value = record.get(f"kzz_{stat}")
        out[f"kzz_{stat}"] = _float_or_none(value)
    return out


def row_from_record(record: Mapping[str, Any]) -> dict[str, Any]:
    """The table row of one case record (see the module docstring for the fields read)."""
    try:
        case = Case.from_dict(record)
    except Exception as exc:
        raise ResultFileError(
            f"case record lacks valid case fields (gait, actuation, speed, clearance): {exc}"
        ) from None
    status = record.get("status")
    if not isinstance(status, str):
        raise ResultFileError(
            f"case record {case.id!r} has no status string (got {status!r}); every record needs "
            "'status'"
        )
    row: dict[str, Any] = {
        "case_id": case.id,
        "robot": case.robot,
        "gait": case.gait,
        "actuation": case.actuation,
        "speed": case.speed,
        "clearance": case.clearance,
        "status": status,
        "cot": _float_or_none(record.get("cot")),
        "mechanical_cot": _float_or_none(record.get("mechanical_cot")),
    }
    row.update(_stiffness_columns(record))
    row.update(_kzz(record))
    row["iterations"] = _int_or_none(record.get("iterations"))
    row["solve_time_s"] = _float_or_none(record.get("solve_time_s"))
    ws = record.get("warm_start_from")
    row["warm_start_from"] = ws if isinstance(ws, str) else None
    row["cold_retry"] = bool(record.get("cold_retry", False))
    row["resim_drift_local"] = _float_or_none(record.get("resim_drift_local"))
    row["loop_gap"] = _float_or_none(record.get("loop_gap"))
    independent = record.get("mesh_independent")
    row["mesh_independent"] = independent if isinstance(independent, bool) else None
    return row


def _row_sort_key(row: Mapping[str, Any]) -> tuple:
    return (
        row["robot"],
        GAITS.index(row["gait"]) if row["gait"] in GAITS else len(GAITS),
        ACTUATIONS.index(row["actuation"]) if row["actuation"] in ACTUATIONS else len(ACTUATIONS),
        row["clearance"],
        row["speed"],
    )


def _columns_of(rows: Iterable[Mapping[str, Any]]) -> list[str]:
    stiffness: list[str] = []
    for row in rows:
        for key in row:
            if key.startswith("k_") and key not in stiffness:
                stiffness.append(key)
    return [*LEADING_COLUMNS, *stiffness, *TRAILING_COLUMNS]


def _format_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "True" if value else "False"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _parse_cell(column: str, text: str) -> Any:
    if text == "":
        return None
    if column in _FLOAT_COLUMNS or column.startswith("k_"):
        return float(text)
    if column in _INT_COLUMNS:
        return int(float(text))
    if column in _BOOL_COLUMNS:
        if text not in ("True", "False"):
            raise ValueError(f"expected True or False, got {text!r}")
        return text == "True"
    return text


@dataclass
class Table:
    """Rows (dicts keyed by column name) in robot, gait, actuation, clearance, speed order.

    Columns: ``case_id, robot, gait, actuation, speed [m/s], clearance [m], status, cot,
    k_<joint> [N m/rad]..., kzz_mean, kzz_min, kzz_max [N/m], iterations, solve_time_s [s],
    warm_start_from, cold_retry``.  Missing values are ``None``.
    """

    rows: list[dict[str, Any]] = field(default_factory=list)
    columns: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.rows = sorted((dict(r) for r in self.rows), key=_row_sort_key)
        if not self.columns:
            self.columns = _columns_of(self.rows)
        for row in self.rows:
            for column in self.columns:
                row.setdefault(column, None)

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.rows)

    @classmethod
    def from_records(cls, records: Iterable[Mapping[str, Any]]) -> Table:
        """Build the table from case records."""
        return cls([row_from_record(r) for r in records])

    @classmethod
    def from_case_files(
        cls, out_dir: str | os.PathLike, cases: Iterable[Case] | None = None
    ) -> Table:
        """Build the table from ``out_dir/cases/*.json`` (only ``cases`` when given).

        Raises:
            ResultFileError: a requested case has no record, or a record is not valid JSON.
        """
        folder = Path(out_dir) / "cases"
        if cases is None:
            paths = sorted(p for p in folder.glob("*.json") if not p.name.startswith("."))
        else:
            paths = [folder / f"{c.id}.json" for c in cases]
        records = []
        for path in paths:
            records.append(read_record(path))
        return cls.from_records(records)

    def converged(self) -> Table:
        """The rows whose status is converged (:func:`~biped_opt.vocabulary.is_converged`)."""
        return Table([r for r in self.rows if is_converged(r["status"])], list(self.columns))

    def select(self, **equal: Any) -> Table:
        """The rows whose given columns equal the given values, e.g. ``select(gait="walk")``."""
        rows = [r for r in self.rows if all(r.get(k) == v for k, v in equal.items())]
        return Table(rows, list(self.columns))

    def to_csv_text(self) -> str:
        """The table as CSV text (header line, then one line per row)."""
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.columns)
        for row in self.rows:
            writer.writerow([_format_cell(row.get(c)) for c in self.columns])
        return buffer.getvalue()

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write the CSV atomically (temp file in the same folder, fsync, rename)."""
        path = Path(path)
        atomic_write_bytes(path, self.to_csv_text().encode("utf-8"))
        return path

    @classmethod
    def from_csv(cls, path: str | os.PathLike) -> Table:
        """Read a table written by :meth:`to_csv`.

        Raises:
            ResultFileError: the file is missing or is not such a table.
        """
        path = Path(path)
        try:
            with path.open(newline="", encoding="utf-8") as fh:
                reader = csv.reader(fh)
                header = next(reader)
                rows = []
                for line_no, values in enumerate(reader, start=2):
                    if len(values) != len(header):
                        raise ValueError(
                            f"line {line_no} has {len(values)} cells, the header {len(header)}"
                        )
                    rows.append({c: _parse_cell(c, v) for c, v in zip(header, values, strict=True)})
        except (OSError, StopIteration, ValueError) as exc:
            raise ResultFileError(
                f"cannot read results table {path}: {exc!r}; expected a summary.csv written by "
                "biped_opt.study"
            ) from None
        missing = [c for c in LEADING_COLUMNS if c not in header]
        if missing:
            raise ResultFileError(f"results table {path} lacks the columns {missing}")
        return cls(rows, header)
