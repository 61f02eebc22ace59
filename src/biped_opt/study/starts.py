"""What the multi-start pass keeps in a case record: verified optima, candidate starts and the
``starts`` bookkeeping of :mod:`biped_opt.study.multistart`."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from biped_opt.study.case_files import case_path
from biped_opt.study.files import atomic_write_bytes
from biped_opt.study.gait_case import DRIFT_LIMIT, RESULTS_DIR, ColdStart
from biped_opt.study.grid import Case
from biped_opt.vocabulary import Actuation, Gait, is_converged

__all__ = [
    "CHAIN",
    "COLD",
    "SOFT_STIFFNESS_GUESSES",
    "ColdStart",
    "DRIFT_LIMIT",
    "MAX_INTERRUPTIONS",
    "PRIMAL",
    "PRIMAL_START_GAITS",
    "PrimalStart",
    "SAME_AS_COLD",
    "STARTED",
    "STARTS_DIR",
    "Start",
    "best_dir",
    "best_tag",
    "candidate_starts",
    "chain_cot",
    "chain_entry",
    "clean_record",
    "finite",
    "init_record",
    "is_verified",
    "slug",
    "total_wall",
    "write_case_record",
]

#: A start interrupted this many times is recorded as an error instead of being solved again.
MAX_INTERRUPTIONS = 2
STARTS_DIR = "starts"
CHAIN = "chain"
COLD = "cold"
STARTED = "started"
SAME_AS_COLD = "same start as cold"
"""Status of a cold start whose guess, clipped to the case's bounds, is the default cold
start's: it is recorded, not solved."""


SOFT_STIFFNESS_GUESSES: tuple[float, ...] = (5.0,)
"""Stiffness guesses k0 [N m/rad] of the extra cold starts of a soft case (the value the rigid
seed is lifted with, :attr:`~biped_opt.gaits.options.GaitOptions.stiffness_guess`; the default
start uses the options' own guess, 20).  Which local optimum a soft solve reaches depends on
k0: on the standard soft walk (0.4 m/s, f_h 0.01 m) k0 = 3, 10, 20 and 40 end at CoT 0.1821
(from 10 on the guess is clipped to the hip's stiffness cap of the mesh, so 10, 20 and 40 are
the same solve), k0 = 5 at 0.1480."""


PRIMAL = "primal"
PRIMAL_START_GAITS: tuple[str, ...] = (Gait.RUN,)
"""Gaits whose speed neighbours are also tried as primal starts (:class:`PrimalStart`).  A
running solve without duals begins with fatrop (:data:`biped_opt.gaits.solve.FIRST_SOLVER`),
which takes another path than IPOPT's dual warm start.  Rigid running at f_h 0.01 m on the
default mesh, each speed started from the chain's gait 0.1 m/s slower: the primal start ends
2.2-2.7 % cheaper at 0.3, 0.4, 0.5, 0.6 and 0.7 m/s (0.4 m/s: 0.20916 against 0.21414), 2.8 %
dearer at 0.8 m/s and at the same optimum at 0.9 and 1.0 m/s; all verified (drift <= 7e-6).
Soft running (0.35 -> 0.4 -> 0.5 -> 0.6 m/s): the same optima both ways, since the chain's
IPOPT attempt stalls and fatrop then solves from the same primal values."""


@dataclass(frozen=True)
class PrimalStart:
    """A neighbouring case's best verified result as a primal start: its trajectories without
    its duals (:meth:`~biped_opt.results.GaitResult.primal_only`).

    Attributes:
        case: the neighbouring case.
    """

    case: Case

    @property
    def id(self) -> str:
        """The neighbour's case id."""
        return self.case.id


def finite(x: Any) -> float | None:
    """``x`` as a float when it is a finite number (not a bool), else None."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    return float(x) if math.isfinite(x) else None


def is_verified(record: Mapping[str, Any]) -> bool:
    """Whether a record is a verified optimum: converged status, finite CoT, local drift known
    and <= :data:`DRIFT_LIMIT`, and ``loops_closed`` not False (absent: no loop check)."""
    drift = finite(record.get("resim_drift_local"))
    return (
        is_converged(record.get("status"))
        and finite(record.get("cot")) is not None
        and drift is not None
        and drift <= DRIFT_LIMIT
        and record.get("loops_closed") is not False
    )


Start = Case | ColdStart | PrimalStart | None


def candidate_starts(case: Case, cases: Iterable[Case]) -> list[tuple[str, Start]]:
    """The starts of a case: ``[(origin, neighbour case, ColdStart, PrimalStart or None), ...]``.

    Cold first (None), for a soft case the cold starts of :data:`SOFT_STIFFNESS_GUESSES`, then
    the previous and next speed [m/s] of the same (robot, gait, actuation, clearance), then the
    next looser and next stricter clearance f_h [m] of the same (robot, gait, actuation,
    speed), each when present in ``cases``; last, for the gaits of
    :data:`PRIMAL_START_GAITS`, the speed neighbours again as :class:`PrimalStart`.
    """
    pool = list(cases)
    same = [
        c for c in pool if (c.robot, c.gait, c.actuation) == (case.robot, case.gait, case.actuation)
    ]
    starts: list[tuple[str, Start]] = [(COLD, None)]
    if case.actuation == Actuation.SOFT:
        for k in SOFT_STIFFNESS_GUESSES:
            label = f"{COLD} k0={k:g}"
            starts.append((label, ColdStart(label, (("stiffness_guess", float(k)),))))
    by_speed = sorted((c for c in same if c.clearance == case.clearance), key=lambda c: c.speed)
    by_clear = sorted((c for c in same if c.speed == case.speed), key=lambda c: c.clearance)
    for label, line, value in (
        ("speed", by_speed, lambda c: c.speed),
        ("clearance", by_clear, lambda c: c.clearance),
    ):
        ids = [c.id for c in line]
        if case.id not in ids:
            continue
        i = ids.index(case.id)
        for j in (i - 1, i + 1):
            if 0 <= j < len(line):
                starts.append((f"{label} {value(line[j]):g}", line[j]))
    if case.gait in PRIMAL_START_GAITS:
        speed_starts = [(o, n) for o, n in starts if o.startswith("speed ")]
        starts += [(f"{o} {PRIMAL}", PrimalStart(n)) for o, n in speed_starts]
    return starts


# ----------------------------------------------------------------------------------------------
# Record bookkeeping


def chain_entry(record: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "key": CHAIN,
        "origin": CHAIN,
        "source": record.get("warm_start_from"),
        "status": record.get("status"),
        "cot": finite(record.get("cot")),
        "verified": is_verified(record),
        "improved_by": 0.0 if is_verified(record) else None,
        "resim_drift_local": finite(record.get("resim_drift_local")),
        "solve_time_s": finite(record.get("solve_time_s")),
        "start_wall_time_s": finite(record.get("wall_time_s")),
        "round": 0,
    }


def total_wall(record: Mapping[str, Any]) -> float:
    """The chain's case wall time plus every start's [s]."""
    return sum(finite(s.get("start_wall_time_s")) or 0.0 for s in record.get("starts") or [])


def init_record(record: dict[str, Any]) -> dict[str, Any]:
    """Add the chain's start entry and ``best_start`` to a sweep record (idempotent)."""
    if not isinstance(record.get("starts"), list):
        record["starts"] = [chain_entry(record)]
        record["best_start"] = 0
        record["promoted"] = True
    return record


def best_tag(record: Mapping[str, Any]) -> str:
    best = int(record.get("best_start") or 0)
    return CHAIN if best == 0 else f"start {best}"


def chain_cot(record: Mapping[str, Any]) -> float | None:
    starts = record.get("starts") or []
    first = starts[0] if starts else chain_entry(record)
    return first["cot"] if first.get("verified") else None


def write_case_record(out: Path, case: Case, record: Mapping[str, Any]) -> None:
    data = json.dumps(record, indent=1, sort_keys=True, allow_nan=False) + "\n"
    atomic_write_bytes(case_path(out, case), data.encode("utf-8"))


def clean_record(value: Any) -> Any:
    """JSON-able form of a solver record (numpy -> Python, non-finite floats -> None)."""
    return json.loads(json.dumps(value, default=_default), parse_constant=lambda _: None)


def _default(obj: Any) -> Any:
    tolist = getattr(obj, "tolist", None)
    return tolist() if callable(tolist) else str(obj)


def slug(index: int, origin: str) -> str:
    return f"{index:02d}-" + origin.replace(" ", "-")


def best_dir(out: str | os.PathLike, case: Case | str, record: Mapping[str, Any]) -> Path:
    """The folder of a case's current best result: its ``starts/`` folder, or the chain's
    ``results/<case id>/`` while the chain's result is the best."""
    case_id = case if isinstance(case, str) else case.id
    best = int(record.get("best_start") or 0)
    starts = record.get("starts") or []
    if best and best < len(starts) and starts[best].get("result_dir"):
        return Path(out) / starts[best]["result_dir"]
    chain_copy = Path(out) / RESULTS_DIR / case_id / STARTS_DIR / CHAIN
    # The copy is named only once complete; before it exists, results/<id>/ is the chain's.
    return chain_copy if chain_copy.is_dir() else Path(out) / RESULTS_DIR / case_id
