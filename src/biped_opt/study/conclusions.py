"""The paper's conclusions, each judged on a study: reproduced, not reproduced, or open.

The paper (sections 3.2.1, 3.2.2 and 4) draws these conclusions from its grid:

1. soft walking is cheaper than rigid, "comparable CoTs at low speed, whereas the energy
   saving becomes more evident as v_w increases";
2. "the soft system can save up to 38% of the CoT as compared to the rigid one at speed
   0.55 m/s";
3. "in case of running the soft actuation allows a considerably lower CoT over the whole
   considered forward speed range";
4. the saving is larger in running than in walking ("especially with regard to running");
5. v_wr = 0.44 m/s rigid, 0.38 m/s soft: "in the soft case, instead, a lower transition
   speed can be observed";
6. v_RS = 0.15 m/s;
7. rigid running "cannot be solved for several values of forward speed", soft running for "a
   considerably wider set";
8. "in walking, K_zz significantly decreases as the forward speed increases. [...] A similar
   trend can be observed also in running";
9. "the order of magnitude of the vertical stiffness in case of running is considerably
   lower compared to that obtained for low-speed walking".

:func:`conclusions` judges each on a study table by a stated rule (the ``rule`` of each
:class:`Verdict`).  Where the paper gives a number, a value within :data:`SPEED_TOLERANCE`
(speeds, the grid step) or :data:`SAVING_TOLERANCE` (savings) of it counts as reproduced:
these tolerances are ours.  A trend counts when the least-squares line through its values rises
(the saving, by more than :data:`SAVING_RISE`) or falls (log K_zz, by more than
log(1 + :data:`KZZ_FALL`)) over the speeds, judged on at least :data:`MIN_SPEEDS` speeds and
half of the gait's speeds in the table.  A conclusion is ``open`` when the study lacks the
cases it needs (for example soft running not converged), with the reason.

The table is that of the headline numbers (:func:`~biped_opt.study.analysis.summarize`):
verified cases only, with the relaxation repair applied.  K_zz (eq. (15)) is read at
f_h = 0.01 m, the clearance of the paper's Fig. 7, or at the clearance with the most soft
cases when the study has none at 0.01 m.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from biped_opt.study.analysis import (
    TableLike,
    converged_speeds,
    lowest_common_speed,
    max_walk_saving,
    repair_relaxation,
    rigid_to_soft_speed,
    soft_cheaper_at_lowest_speed,
    soft_saving,
    usable,
    walk_saving,
    walk_to_run_speed,
)
from biped_opt.study.headline import PAPER
from biped_opt.vocabulary import Actuation, Gait

__all__ = [
    "KZZ_FALL",
    "KZZ_ORDER_RATIO",
    "MIN_SPEEDS",
    "SAVING_RISE",
    "SAVING_TOLERANCE",
    "SPEED_TOLERANCE",
    "Verdict",
    "conclusions",
]

SPEED_TOLERANCE = 0.05
"""A transition speed within this of the paper's counts as reproduced [m/s] (the grid step)."""

SAVING_TOLERANCE = 0.05
"""A maximum saving within this of the paper's 38 % counts as reproduced [-] (5 points)."""

KZZ_ORDER_RATIO = 10.0
"""'An order of magnitude lower': slow-walk K_zz over median running K_zz at least this [-]."""

SAVING_RISE = 0.01
"""'The saving grows with speed': its least-squares line rises by more than this over the
common speed range [-] (1 point)."""

KZZ_FALL = 0.1
"""'K_zz decreases with speed': its least-squares line in log K_zz falls by more than
log(1 + KZZ_FALL) over the speed range [-] (10 %)."""

MIN_SPEEDS = 3
"""A trend (saving or K_zz against speed) is judged on at least this many speeds, and on at
least half of the gait's speeds in the table (:func:`_coverage`)."""

REPRODUCED, NOT_REPRODUCED, OPEN = "reproduced", "not reproduced", "open"

_KZZ_CLEARANCE = 0.01  # [m], the paper's Fig. 7


@dataclass(frozen=True)
class Verdict:
    """One conclusion of the paper judged on a study.

    Attributes:
        claim: the conclusion, in words.
        paper: the paper's number or statement.
        ours: the study's number(s).
        verdict: ``"reproduced"``, ``"not reproduced"`` or ``"open"``.
        rule: how the verdict is decided, or why it is open.
    """

    claim: str
    paper: str
    ours: str
    verdict: str
    rule: str

    def to_dict(self) -> dict[str, str]:
        """The fields as a JSON-ready dict."""
        return {
            "claim": self.claim,
            "paper": self.paper,
            "ours": self.ours,
            "verdict": self.verdict,
            "rule": self.rule,
        }


def _judge(ok: bool) -> str:
    return REPRODUCED if ok else NOT_REPRODUCED


def _pct(x: float) -> str:
    return f"{100.0 * x:.1f} %"


def _range(lo: str, hi: str) -> str:
    """``"lo to hi"``, or ``lo`` alone when both are the same text."""
    return lo if lo == hi else f"{lo} to {hi}"


def _speeds(n: int) -> str:
    return f"{n} speed" if n == 1 else f"{n} speeds"


def _slope(x: Sequence[float], y: Sequence[float]) -> float:
    """Least-squares slope of y against x."""
    return float(np.polyfit(np.asarray(x, float), np.asarray(y, float), 1)[0])


def _present(rows: Sequence[Mapping[str, Any]], gait: str, actuation: str) -> bool:
    return any(r["gait"] == gait and r["actuation"] == actuation for r in rows)


def _missing(rows: Sequence[Mapping[str, Any]], needed: Sequence[tuple[str, str]]) -> str:
    """Why a conclusion needing these (gait, actuation) curves is open."""
    absent = [f"{a} {g}" for g, a in needed if not _present(rows, g, a)]
    if absent:
        return f"{' and '.join(absent)} not in this grid"
    return "too few verified cases: needs " + " and ".join(f"{a} {g}" for g, a in needed)


def _coverage(rows: Sequence[Mapping[str, Any]], gait: str, speeds: Sequence[float]) -> str | None:
    """Why a trend over ``speeds`` of ``gait`` cannot be judged yet (None: it can): fewer than
    :data:`MIN_SPEEDS` of them, or fewer than half of the gait's speeds in the table."""
    tried = {float(r["speed"]) for r in rows if r["gait"] == gait}
    if len(speeds) >= MIN_SPEEDS and 2 * len(speeds) >= len(tried):
        return None
    return (
        f"values at {len(speeds)} of the table's {_speeds(len(tried))} of {gait}; a trend is "
        f"judged on at least {MIN_SPEEDS} speeds and at least half of them"
    )


_WALKS = ((Gait.WALK, Actuation.RIGID), (Gait.WALK, Actuation.SOFT))
_RUNS = ((Gait.RUN, Actuation.RIGID), (Gait.RUN, Actuation.SOFT))


def _lacking(
    claim: str, paper: str, rows: Sequence[Mapping[str, Any]], needed: Sequence[tuple[str, str]]
) -> Verdict:
    """An open verdict for want of the (gait, actuation) curves ``needed``."""
    return Verdict(claim, paper, "—", OPEN, _missing(rows, needed))


def _walk_saving_trend(rows: list[dict[str, Any]]) -> Verdict:
    savings = walk_saving(rows)
    claim = "soft walking cheaper than rigid, the saving growing with speed"
    paper = "comparable at low speed, the saving more evident as speed increases"
    if not savings:
        return _lacking(claim, paper, rows, _WALKS)
    v, s = zip(*savings, strict=True)
    ours = f"saving {_range(_pct(min(s)), _pct(max(s)))} at {_range(f'{v[0]:g}', f'{v[-1]:g}')} m/s"
    short = _coverage(rows, Gait.WALK, v)
    if short:
        return Verdict(claim, paper, ours, OPEN, short)
    slope = _slope(v, s)
    ours += f" ({_speeds(len(v))}); trend {100 * slope:+.0f} points per m/s"
    ok = slope * (v[-1] - v[0]) > SAVING_RISE and s[-1] > 0
    rule = (
        f"the least-squares line of the saving against speed rises by more than "
        f"{100 * SAVING_RISE:g} point over the common speeds, and soft is cheaper at the highest"
    )
    return Verdict(claim, paper, ours, _judge(ok), rule)


def _max_saving(rows: list[dict[str, Any]]) -> Verdict:
    saving, speed = max_walk_saving(rows)
    claim = "maximum walking saving"
    paper = f"{100 * PAPER['max_walk_saving']:.0f} % at {PAPER['max_walk_saving_speed']:g} m/s"
    if saving is None:
        return _lacking(claim, paper, rows, _WALKS)
    ours = f"{_pct(saving)} at {speed:g} m/s"
    ok = (
        abs(saving - PAPER["max_walk_saving"]) <= SAVING_TOLERANCE
        and abs(speed - PAPER["max_walk_saving_speed"]) <= SPEED_TOLERANCE + 1e-9
    )
    rule = f"within {100 * SAVING_TOLERANCE:.0f} points and {SPEED_TOLERANCE:g} m/s of the paper's"
    short = _coverage(rows, Gait.WALK, [v for v, _ in walk_saving(rows)])
    if short and saving <= PAPER["max_walk_saving"] + SAVING_TOLERANCE:
        # A maximum over more speeds can only grow: above the paper's it is decided already.
        return Verdict(claim, paper, ours, OPEN, short)
    return Verdict(claim, paper, ours, _judge(ok), rule)


def _soft_running(rows: list[dict[str, Any]]) -> Verdict:
    savings = soft_saving(rows, Gait.RUN)
    claim = "soft running cheaper than rigid over the whole speed range"
    paper = "considerably lower CoT over the whole range"
    if not savings:
        return _lacking(claim, paper, rows, _RUNS)
    cheaper = [v for v, s in savings if s > 0]
    ours = f"soft cheaper at {len(cheaper)} of {_speeds(len(savings))} in common; saving " + _range(
        _pct(min(s for _, s in savings)), _pct(max(s for _, s in savings))
    )
    rule = "soft below rigid at every speed where both running gaits are verified"
    short = _coverage(rows, Gait.RUN, [v for v, _ in savings])
    if short and len(cheaper) == len(savings):
        return Verdict(claim, paper, ours, OPEN, short)
    return Verdict(claim, paper, ours, _judge(len(cheaper) == len(savings)), rule)


def _especially_running(rows: list[dict[str, Any]]) -> Verdict:
    walk, run = walk_saving(rows), soft_saving(rows, Gait.RUN)
    claim = "the saving larger in running than in walking"
    paper = "remarkable saving, especially with regard to running"
    if not walk or not run:
        return _lacking(claim, paper, rows, _WALKS + _RUNS)
    mean_walk = float(np.mean([s for _, s in walk]))
    mean_run = float(np.mean([s for _, s in run]))
    ours = f"mean saving: running {_pct(mean_run)}, walking {_pct(mean_walk)}"
    rule = "mean saving over the common speeds of running > that of walking"
    short = _coverage(rows, Gait.WALK, [v for v, _ in walk]) or _coverage(
        rows, Gait.RUN, [v for v, _ in run]
    )
    if short:
        return Verdict(claim, paper, ours, OPEN, short)
    return Verdict(claim, paper, ours, _judge(mean_run > mean_walk), rule)


def _walk_to_run(rows: list[dict[str, Any]]) -> list[Verdict]:
    out = []
    values = {}
    for act in (Actuation.RIGID, Actuation.SOFT):
        key = f"v_wr_{act}"
        v = walk_to_run_speed(rows, act)
        values[act] = v
        claim, paper = f"walk-to-run speed v_wr, {act}", f"{PAPER[key]:g} m/s"
        if v is None:
            reason = _missing(rows, [(Gait.WALK, act), (Gait.RUN, act)])
            if _present(rows, Gait.WALK, act) and _present(rows, Gait.RUN, act):
                reason = "the best running and walking curves do not cross in the grid"
            out.append(Verdict(claim, paper, "—", OPEN, reason))
            continue
        ok = abs(v - PAPER[key]) <= SPEED_TOLERANCE + 1e-9
        rule = f"within {SPEED_TOLERANCE:g} m/s (the grid step) of the paper's"
        out.append(Verdict(claim, paper, f"{v:.3f} m/s", _judge(ok), rule))
    claim, paper = "v_wr lower when soft", "0.38 < 0.44 m/s"
    rigid, soft = values[Actuation.RIGID], values[Actuation.SOFT]
    if rigid is None or soft is None:
        out.append(Verdict(claim, paper, "—", OPEN, "needs v_wr of both actuations"))
    else:
        ours = f"{soft:.3f} {'<' if soft < rigid else '>='} {rigid:.3f} m/s"
        out.append(Verdict(claim, paper, ours, _judge(soft < rigid), "v_wr soft < v_wr rigid"))
    return out


def _rigid_to_soft(rows: list[dict[str, Any]]) -> Verdict:
    claim, paper = "rigid-to-soft speed v_RS", f"{PAPER['v_rs']:g} m/s"
    v = rigid_to_soft_speed(rows, rule="first")
    rule = (
        f"first speed at which soft drops below rigid (best over gaits and f_h), within "
        f"{SPEED_TOLERANCE:g} m/s of the paper's"
    )
    if v is not None:
        ok = abs(v - PAPER["v_rs"]) <= SPEED_TOLERANCE + 1e-9
        return Verdict(claim, paper, f"{v:.3f} m/s", _judge(ok), rule)
    low = lowest_common_speed(rows)
    if low is not None and soft_cheaper_at_lowest_speed(rows):
        ours = f"soft cheaper already at the lowest common speed, {low:g} m/s"
        return Verdict(claim, paper, ours, NOT_REPRODUCED, rule)
    if low is None:
        return Verdict(claim, paper, "—", OPEN, "no speed with both a rigid and a soft case")
    return Verdict(claim, paper, "soft never cheaper than rigid", NOT_REPRODUCED, rule)


def _running_feasibility(rows: list[dict[str, Any]]) -> Verdict:
    claim = "rigid running solvable on a limited subset, soft on a wider set"
    paper = "rigid: a limited subset of 0.1-1.0 m/s; soft: considerably wider"
    tried = {
        a: sorted({r["speed"] for r in rows if r["gait"] == Gait.RUN and r["actuation"] == a})
        for a in (Actuation.RIGID, Actuation.SOFT)
    }
    if not tried[Actuation.RIGID] or not tried[Actuation.SOFT]:
        return _lacking(claim, paper, rows, _RUNS)
    got = {a: converged_speeds(rows, Gait.RUN, a) for a in tried}
    ours = "; ".join(f"{a}: {len(got[a])} of {_speeds(len(tried[a]))}" for a in tried)
    rigid_limited = len(got[Actuation.RIGID]) < len(tried[Actuation.RIGID])
    ok = rigid_limited and len(got[Actuation.SOFT]) > len(got[Actuation.RIGID])
    rule = "rigid fails at some speed and soft is verified at more speeds than rigid"
    if len(tried[Actuation.SOFT]) < len(tried[Actuation.RIGID]):
        n_soft, n_rigid = len(tried[Actuation.SOFT]), len(tried[Actuation.RIGID])
        short = f"soft running has {n_soft} of the {n_rigid} rigid running speeds in the table"
        return Verdict(claim, paper, ours, OPEN, short)
    return Verdict(claim, paper, ours, _judge(ok), rule)


def _kzz_rows(rows: list[dict[str, Any]]) -> tuple[float | None, list[dict[str, Any]]]:
    """(clearance, the verified soft rows with K_zz at it)."""
    soft = [
        r
        for r in rows
        if r["actuation"] == Actuation.SOFT
        and usable(r)
        and isinstance(r.get("kzz_mean"), float)
        and math.isfinite(r["kzz_mean"])
        and r["kzz_mean"] > 0
    ]
    if not soft:
        return None, []
    values = [float(r["clearance"]) for r in soft]
    if any(abs(v - _KZZ_CLEARANCE) < 1e-9 for v in values):
        fh = _KZZ_CLEARANCE
    else:
        fh = min(set(values), key=lambda v: (-values.count(v), v))
    return fh, [r for r in soft if abs(float(r["clearance"]) - fh) < 1e-9]


def _kzz_trend(rows: list[dict[str, Any]]) -> list[Verdict]:
    fh, soft = _kzz_rows(rows)
    out = []
    for gait, paper in (
        (Gait.WALK, "K_zz significantly decreases as the speed increases"),
        (Gait.RUN, "a similar trend in running"),
    ):
        claim = f"stance-leg K_zz falls with speed, {gait}"
        pts = sorted((float(r["speed"]), float(r["kzz_mean"])) for r in soft if r["gait"] == gait)
        short = _coverage(rows, gait, [v for v, _ in pts])
        if not pts:
            out.append(Verdict(claim, paper, "—", OPEN, f"{short} (soft, with K_zz)"))
            continue
        v, k = zip(*pts, strict=True)
        ours = _range(f"{k[0]:.3g} N/m at {v[0]:g} m/s", f"{k[-1]:.3g} N/m at {v[-1]:g} m/s")
        ours += f" ({_speeds(len(v))}, f_h = {fh:g} m)"
        if short:
            out.append(Verdict(claim, paper, ours, OPEN, short))
            continue
        slope = _slope(v, np.log(k))
        ours += f"; log-slope {slope:+.2f} per m/s"
        rule = (
            f"the least-squares line of log K_zz (mean over the stance) against speed falls "
            f"by more than {100 * KZZ_FALL:g} % over the speeds"
        )
        ok = slope * (v[-1] - v[0]) < -math.log1p(KZZ_FALL)
        out.append(Verdict(claim, paper, ours, _judge(ok), rule))
    claim = "running K_zz an order of magnitude below slow walking"
    paper = "considerably lower order of magnitude"
    walk = sorted((float(r["speed"]), float(r["kzz_mean"])) for r in soft if r["gait"] == Gait.WALK)
    run = [float(r["kzz_mean"]) for r in soft if r["gait"] == Gait.RUN]
    if not walk or not run:
        out.append(Verdict(claim, paper, "—", OPEN, "needs verified soft walking and running"))
        return out
    short = _coverage(rows, Gait.RUN, [float(r["speed"]) for r in soft if r["gait"] == Gait.RUN])
    if short:
        out.append(Verdict(claim, paper, "—", OPEN, f"{short} (soft run, with K_zz)"))
        return out
    ratio = walk[0][1] / float(np.median(run))
    ours = (
        f"slowest walk ({walk[0][0]:g} m/s) {walk[0][1]:.3g} N/m, median run "
        f"{float(np.median(run)):.3g} N/m: ratio {ratio:.3g}"
    )
    rule = f"K_zz of the slowest soft walk >= {KZZ_ORDER_RATIO:g} x the median soft-run K_zz"
    out.append(Verdict(claim, paper, ours, _judge(ratio >= KZZ_ORDER_RATIO), rule))
    return out


def conclusions(table: TableLike, robot: str | None = None) -> list[Verdict]:
    """The paper's conclusions (module docstring) judged on a study table, in the paper's order.

    Args:
        table: the study table (a :class:`~biped_opt.study.table.Table`, a CSV path or rows).
        robot: the robot whose rows to judge when the table holds several.

    Returns:
        One :class:`Verdict` per conclusion: 12, since v_wr counts per actuation and as their
        order, and K_zz per gait and as the running-to-walking ratio.
    """
    rows, _ = repair_relaxation(table, robot)
    return [
        _walk_saving_trend(rows),
        _max_saving(rows),
        _soft_running(rows),
        _especially_running(rows),
        *_walk_to_run(rows),
        _rigid_to_soft(rows),
        _running_feasibility(rows),
        *_kzz_trend(rows),
    ]
