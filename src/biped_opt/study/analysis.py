"""Analysis of a study table, as in section 3.2 of the paper.

Only rows whose status is converged (:func:`~biped_opt.vocabulary.is_converged`), whose CoT
is finite and which pass the re-simulation checks they carry (``resim_drift_local`` <=
:data:`~biped_opt.results.verification.DRIFT_LIMIT`, ``loop_gap`` <=
:data:`~biped_opt.results.verification.LOOP_GAP_LIMIT`; a row without them, e.g. of an older
table, is not judged) count: a converged case that fails them is not a gait of the robot and
is left out of every curve and headline number.  Curves are piecewise linear in the speed
between their samples.

- :func:`best_cot`: best CoT over the clearances f_h at each speed, per (gait, actuation)
  (Fig. 6 of the paper).
- :func:`~biped_opt.study.crossing.transition_speed`: the speed from which one curve stays
  below another (linear interpolation of the crossing of their difference); used for
- :func:`walk_to_run_speed` (v_wr, rigid and soft) and :func:`rigid_to_soft_speed` (v_RS, the
  first speed at which soft becomes cheaper; the last crossing as a second rule).
- :func:`soft_saving` (one gait), :func:`walk_saving`, :func:`max_walk_saving`: saving of
  soft over rigid actuation, 1 - CoT_soft / CoT_rigid.
- :func:`converged_speeds`: the speeds at which a (gait, actuation) has a converged case.
- :func:`relaxation_violations`: the cases that break the relaxation property of the clearance
  (a stricter f_h cannot be cheaper), and :func:`repair_relaxation`, the table with none.
- :func:`summarize`: all of the above as the numbers of ``study.json``.

The relaxation property
    The clearance constraint asks the swing foot to stay at least f_h above the ground, so a
    gait feasible at a clearance is feasible at every lower (looser) one: at a given (gait,
    actuation, speed) the optimal CoT cannot decrease as f_h increases.  A converged CoT at a
    stricter f_h below the CoT at a looser one is a local optimum of the looser case (or a
    result of the stricter case that is not feasible), not the global optimum.  The repair
    replaces each converged CoT by the lowest converged CoT at the same or a stricter clearance
    (the stricter gait is a feasible point of the looser problem, so this is an upper bound on
    the looser optimum that the solve missed); the repaired table is non-decreasing in f_h.
    The best CoT over f_h at a speed is the same in both tables, so the transition speeds and
    savings below do not change; the per-clearance curves (Fig. 5) and the choice of the best
    clearance do.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from biped_opt.errors import ProblemDefinitionError
from biped_opt.results.verification import DRIFT_LIMIT, LOOP_GAP_LIMIT
from biped_opt.study.crossing import first_crossing_speed, transition_speed
from biped_opt.study.table import Table
from biped_opt.vocabulary import Actuation, Gait, is_converged

TableLike = Table | str | os.PathLike | Iterable[Mapping[str, Any]]


@dataclass
class Curve:
    """Best CoT against speed for one (gait, actuation) or one actuation over gaits.

    Attributes:
        speeds: increasing forward speeds [m/s].
        cot: best CoT at each speed [-].
        rows: the table row giving the best CoT at each speed (its clearance, stiffness, K_zz).
    """

    label: str
    speeds: list[float] = field(default_factory=list)
    cot: list[float] = field(default_factory=list)
    rows: list[dict[str, Any]] = field(default_factory=list)

    @property
    def clearances(self) -> list[float]:
        """The clearance f_h [m] of the best case at each speed."""
        return [r["clearance"] for r in self.rows]

    def __len__(self) -> int:
        return len(self.speeds)


def _as_rows(table: TableLike, robot: str | None) -> list[dict[str, Any]]:
    if isinstance(table, Table):
        rows = table.rows
    elif isinstance(table, (str, os.PathLike)):
        rows = Table.from_csv(Path(table)).rows
    else:
        rows = [dict(r) for r in table]
    robots = sorted({r.get("robot") for r in rows if r.get("robot") is not None})
    if robot is not None:
        rows = [r for r in rows if r.get("robot") in (robot, None)]
    elif len(robots) > 1:
        raise ProblemDefinitionError(
            f"the table holds several robots {robots}; pass robot=<one of them>"
        )
    return rows


def _number(x: Any) -> float | None:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        return None
    return float(x)


def fails_verification(row: Mapping[str, Any]) -> bool:
    """Whether a row's re-simulation checks exceed their limits (drift > DRIFT_LIMIT or loop
    gap > LOOP_GAP_LIMIT [m]); False when the row does not carry them."""
    drift, gap = _number(row.get("resim_drift_local")), _number(row.get("loop_gap"))
    return (drift is not None and drift > DRIFT_LIMIT) or (gap is not None and gap > LOOP_GAP_LIMIT)


def usable(row: Mapping[str, Any]) -> bool:
    """Whether a row counts: converged, finite CoT, re-simulation checks passed (or absent)."""
    return (
        is_converged(row.get("status"))
        and _number(row.get("cot")) is not None
        and not fails_verification(row)
    )


def _best_by_speed(rows: Iterable[Mapping[str, Any]], label: str) -> Curve:
    best: dict[float, Mapping[str, Any]] = {}
    for row in rows:
        if not usable(row):
            continue
        v = float(row["speed"])
        current = best.get(v)
        # Ties: the lower clearance wins, so the choice is deterministic.
        if current is None or (row["cot"], row["clearance"]) < (
            current["cot"],
            current["clearance"],
        ):
            best[v] = row
    speeds = sorted(best)
    return Curve(
        label,
        speeds,
        [float(best[v]["cot"]) for v in speeds],
        [dict(best[v]) for v in speeds],
    )


def best_cot(table: TableLike, robot: str | None = None) -> dict[tuple[str, str], Curve]:
    """Best CoT over clearance at each speed, for each (gait, actuation) present (Fig. 6)."""
    rows = _as_rows(table, robot)
    keys = sorted({(r["gait"], r["actuation"]) for r in rows})
    return {
        (g, a): _best_by_speed(
            (r for r in rows if r["gait"] == g and r["actuation"] == a), f"{a} {g}"
        )
        for g, a in keys
    }


def best_over_gaits(table: TableLike, actuation: str, robot: str | None = None) -> Curve:
    """Best CoT over gaits and clearances at each speed for one actuation."""
    rows = _as_rows(table, robot)
    return _best_by_speed((r for r in rows if r["actuation"] == actuation), f"{actuation} best")


def walk_to_run_speed(table: TableLike, actuation: str, robot: str | None = None) -> float | None:
    """Walk-to-run transition speed v_wr [m/s] for one actuation (section 3.2.1).

    The speed from which the best running CoT (over clearance) stays below the best walking CoT
    (:func:`transition_speed` with a = walk, b = run); None without such a crossing.
    """
    curves = best_cot(table, robot)
    walk = curves.get((Gait.WALK, actuation), Curve("walk"))
    run = curves.get((Gait.RUN, actuation), Curve("run"))
    return transition_speed(walk.speeds, walk.cot, run.speeds, run.cot)


def rigid_to_soft_speed(
    table: TableLike, robot: str | None = None, rule: str = "first"
) -> float | None:
    """Rigid-to-soft transition speed v_RS [m/s] (section 3.2.1).

    The paper: "a rigid-to-soft speed transition v_RS, i.e. a speed at which soft actuation
    becomes more efficient than rigid actuation, can also be identified: namely,
    v_RS = 0.15 m/s", read with its walking curves, where "the rigid model and the soft one
    present comparable CoTs at low speed, whereas the energy saving becomes more evident as v_w
    increases".  Let S(v) and R(v) be the best CoT over gaits and clearances at speed v of the
    soft and of the rigid model (converged cases only), piecewise linear between the speeds
    where they exist.

    * ``rule="first"`` (the paper's reading, the default): the lowest speed at which S drops
      below R, the zero of the linear interpolation of S - R at its first sign change
      (:func:`first_crossing_speed`).  None when soft is already cheaper at the lowest common
      speed (see :func:`soft_cheaper_at_lowest_speed`) or never cheaper.
    * ``rule="last"``: the lowest speed from which S stays below R up to the top of the common
      range (:func:`transition_speed`); differs from ``"first"`` when the curves cross again.
    """
    soft = best_over_gaits(table, Actuation.SOFT, robot)
    rigid = best_over_gaits(table, Actuation.RIGID, robot)
    if rule == "first":
        return first_crossing_speed(rigid.speeds, rigid.cot, soft.speeds, soft.cot)
    if rule == "last":
        return transition_speed(rigid.speeds, rigid.cot, soft.speeds, soft.cot)
    raise ProblemDefinitionError(f"unknown v_RS rule {rule!r}; valid: 'first', 'last'")


def _at_lowest_common_speed(
    table: TableLike, robot: str | None
) -> tuple[float | None, float, float]:
    """(v [m/s], soft CoT, rigid CoT) at the lowest speed both best-over-gaits curves have;
    v is None without a common speed."""
    soft = best_over_gaits(table, Actuation.SOFT, robot)
    rigid = best_over_gaits(table, Actuation.RIGID, robot)
    common = sorted(set(soft.speeds) & set(rigid.speeds))
    if not common:
        return None, math.nan, math.nan
    v = common[0]
    return v, soft.cot[soft.speeds.index(v)], rigid.cot[rigid.speeds.index(v)]


def lowest_common_speed(table: TableLike, robot: str | None = None) -> float | None:
    """The lowest speed [m/s] at which both the soft and the rigid best-over-gaits curves have a
    value (None: no common speed)."""
    return _at_lowest_common_speed(table, robot)[0]


def soft_cheaper_at_lowest_speed(table: TableLike, robot: str | None = None) -> bool | None:
    """Whether the best soft CoT is below the best rigid one at the lowest speed both have
    (None without a common speed): then v_RS lies at or below the studied speed range."""
    v, soft, rigid = _at_lowest_common_speed(table, robot)
    return None if v is None else bool(soft < rigid)


def soft_saving(table: TableLike, gait: str, robot: str | None = None) -> list[tuple[float, float]]:
    """Saving of soft over rigid actuation in one gait, 1 - CoT_soft / CoT_rigid, at each
    common speed.

    Best CoT over clearance for each; speeds where both converged.  Returns
    ``[(speed [m/s], saving [-]), ...]`` by increasing speed.
    """
    curves = best_cot(table, robot)
    rigid = curves.get((gait, Actuation.RIGID), Curve(f"rigid {gait}"))
    soft = curves.get((gait, Actuation.SOFT), Curve(f"soft {gait}"))
    r = dict(zip(rigid.speeds, rigid.cot, strict=True))
    out = []
    for v, c_soft in zip(soft.speeds, soft.cot, strict=True):
        if v in r and r[v] != 0.0:
            out.append((v, 1.0 - c_soft / r[v]))
    return out


def walk_saving(table: TableLike, robot: str | None = None) -> list[tuple[float, float]]:
    """:func:`soft_saving` of walking: the saving of soft over rigid walking at each common
    speed, ``[(speed [m/s], saving [-]), ...]``."""
    return soft_saving(table, Gait.WALK, robot)


def max_walk_saving(
    table: TableLike, robot: str | None = None
) -> tuple[float | None, float | None]:
    """(maximum walking saving [-], its speed [m/s]); (None, None) without common speeds.

    Ties go to the lower speed.
    """
    savings = walk_saving(table, robot)
    if not savings:
        return None, None
    speed, saving = max(savings, key=lambda vs: (vs[1], -vs[0]))
    return saving, speed


def converged_speeds(
    table: TableLike, gait: str, actuation: str, robot: str | None = None
) -> list[float]:
    """Speeds [m/s] where (gait, actuation) has at least one converged case (any clearance)."""
    rows = _as_rows(table, robot)
    return sorted(
        {
            float(r["speed"])
            for r in rows
            if r["gait"] == gait and r["actuation"] == actuation and usable(r)
        }
    )


RELAXATION_TOLERANCE = 0.01
"""A stricter clearance may be cheaper than a looser one by at most this (relative) [-]."""


def _by_clearance(rows: Iterable[Mapping[str, Any]]) -> dict[tuple, list[Mapping[str, Any]]]:
    """Usable rows grouped by (gait, actuation, speed), each group by increasing clearance."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for row in rows:
        if usable(row):
            key = (row["gait"], row["actuation"], float(row["speed"]))
            groups.setdefault(key, []).append(row)
    return {k: sorted(g, key=lambda r: float(r["clearance"])) for k, g in sorted(groups.items())}


def relaxation_violations(
    table: TableLike, tolerance: float = RELAXATION_TOLERANCE, robot: str | None = None
) -> list[dict[str, Any]]:
    """Every pair of converged cases that breaks the relaxation property of the clearance.

    At each (gait, actuation, speed), for every looser clearance f_a < stricter f_b (both
    converged, finite CoT), a violation is ``cot_b < (1 - tolerance) * cot_a``: the stricter
    case is cheaper by more than ``tolerance``.

    Returns:
        ``[{"gait", "actuation", "speed" [m/s], "loose_clearance", "strict_clearance" [m],
        "loose_cot", "strict_cot" [-], "gap" [-] = (loose_cot - strict_cot) / loose_cot,
        "loose_case", "strict_case"}, ...]`` by gait, actuation, speed, clearances.

    Raises:
        ProblemDefinitionError: ``tolerance`` not in [0, 1).
    """
    if not (isinstance(tolerance, (int, float)) and 0.0 <= tolerance < 1.0):
        raise ProblemDefinitionError(f"tolerance must be in [0, 1), got {tolerance!r}")
    out = []
    for (gait, actuation, speed), group in _by_clearance(_as_rows(table, robot)).items():
        for i, loose in enumerate(group):
            for strict in group[i + 1 :]:
                a, b = float(loose["cot"]), float(strict["cot"])
                if b < (1.0 - tolerance) * a:
                    out.append(
                        {
                            "gait": gait,
                            "actuation": actuation,
                            "speed": speed,
                            "loose_clearance": float(loose["clearance"]),
                            "strict_clearance": float(strict["clearance"]),
                            "loose_cot": a,
                            "strict_cot": b,
                            "gap": (a - b) / a,
                            "loose_case": loose.get("case_id"),
                            "strict_case": strict.get("case_id"),
                        }
                    )
    return out


def repair_relaxation(
    table: TableLike, robot: str | None = None
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The table with no relaxation violation, and the values it changed.

    Each converged CoT at (gait, actuation, speed, f_h) becomes the lowest converged CoT at the
    same (gait, actuation, speed) and a clearance >= f_h (see the module docstring); other rows
    are unchanged.  A changed row keeps its solved value as ``cot_solved`` and names the case
    whose CoT it took in ``cot_from_case``.

    Returns:
        (rows, changes): the repaired rows (copies), and ``[{"case_id", "cot_solved",
        "cot" [-], "from_case", "from_clearance" [m]}, ...]``.
    """
    rows = [dict(r) for r in _as_rows(table, robot)]
    changes = []
    for group in _by_clearance(rows).values():
        best: Mapping[str, Any] | None = None
        for row in reversed(group):  # strictest first
            if best is None or float(row["cot"]) <= float(best["cot"]):
                best = row
                continue
            changes.append(
                {
                    "case_id": row.get("case_id"),
                    "cot_solved": float(row["cot"]),
                    "cot": float(best["cot"]),
                    "from_case": best.get("case_id"),
                    "from_clearance": float(best["clearance"]),
                }
            )
            row.update(cot_solved=row["cot"], cot=float(best["cot"]))
            row["cot_from_case"] = best.get("case_id")
    changes.sort(key=lambda c: str(c["case_id"]))
    return rows, changes


def summarize(table: TableLike, robot: str | None = None) -> dict[str, Any]:
    """The headline numbers of a study (keys of ``study.json``, without the wall time).

    Keys: ``v_wr_rigid``, ``v_wr_soft``, ``v_rs`` (first crossing, the paper's reading),
    ``v_rs_last`` (last crossing) [m/s] or None, ``soft_cheaper_at_lowest_speed`` and
    ``lowest_common_speed`` [m/s] (the speed it is judged at);
    ``max_walk_saving`` [-] (0-1)
    and ``max_walk_saving_speed`` [m/s] or None; ``walk_saving`` as [[speed, saving], ...];
    ``rigid_run_speeds``, ``soft_run_speeds`` [m/s]; ``cases``, ``converged`` (counts);
    ``relaxation_violations`` (:func:`relaxation_violations` of the table, tolerance
    ``relaxation_tolerance``) and ``relaxation_repaired`` (the values changed by
    :func:`repair_relaxation`).

    The headline numbers are computed from the repaired table, which has no violation (their
    best-over-f_h values equal the raw table's; see the module docstring).
    """
    raw = _as_rows(table, robot)
    rows, changes = repair_relaxation(raw)
    saving, saving_speed = max_walk_saving(rows)
    return {
        "v_wr_rigid": walk_to_run_speed(rows, Actuation.RIGID),
        "v_wr_soft": walk_to_run_speed(rows, Actuation.SOFT),
        "v_rs": rigid_to_soft_speed(rows, rule="first"),
        "v_rs_last": rigid_to_soft_speed(rows, rule="last"),
        "soft_cheaper_at_lowest_speed": soft_cheaper_at_lowest_speed(rows),
        "lowest_common_speed": lowest_common_speed(rows),
        "max_walk_saving": saving,
        "max_walk_saving_speed": saving_speed,
        "walk_saving": [[v, s] for v, s in walk_saving(rows)],
        "rigid_run_speeds": converged_speeds(rows, Gait.RUN, Actuation.RIGID),
        "soft_run_speeds": converged_speeds(rows, Gait.RUN, Actuation.SOFT),
        "cases": len(rows),
        "converged": sum(1 for r in rows if is_converged(r.get("status"))),
        "verified": sum(1 for r in rows if usable(r)),
        "relaxation_tolerance": RELAXATION_TOLERANCE,
        "relaxation_violations": relaxation_violations(raw),
        "relaxation_repaired": changes,
    }
