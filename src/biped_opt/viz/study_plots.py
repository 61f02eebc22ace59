"""Study figures from a table of cases: CoT over speed (paper Figs. 5 and 6) and the stance
leg's vertical stiffness K_zz over speed (paper Fig. 7).

Table schema
------------
The study functions read a table of cases: a ``pandas.DataFrame``, or any iterable of mappings
(e.g. rows of ``csv.DictReader``; numbers may be strings, empty cells are missing values).
Columns read:

============  ========  ===========================================================
column        unit      meaning
============  ========  ===========================================================
gait          -         ``"walk"`` or ``"run"``
actuation     -         ``"rigid"`` or ``"soft"``
speed         [m/s]     forward speed v
clearance     [m]       minimum swing foot clearance f_h
status        -         solver status; rows whose status is not in ``statuses``
                        (default ``CONVERGED_STATUSES``) are left out
cot           [-]       cost of transport, eq. (7)
kzz_mean      [N/m]     mean over the half cycle of K_zz of the stance leg, eq. (15)
kzz_min       [N/m]     its minimum
kzz_max       [N/m]     its maximum
============  ========  ===========================================================
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes

from biped_opt.viz._errors import VisualizationError
from biped_opt.viz.canvas import axes_or_new
from biped_opt.vocabulary import Actuation, Gait, Status

__all__ = [
    "ACTUATIONS",
    "CONVERGED_STATUSES",
    "GAITS",
    "TABLE_COLUMNS",
    "plot_best_cot",
    "plot_cot_vs_speed",
    "plot_kzz_vs_speed",
]

TABLE_COLUMNS: tuple[str, ...] = (
    "gait",
    "actuation",
    "speed",
    "clearance",
    "status",
    "cot",
    "kzz_mean",
    "kzz_min",
    "kzz_max",
)
GAITS: tuple[Gait, ...] = tuple(Gait)
ACTUATIONS: tuple[Actuation, ...] = tuple(Actuation)
CONVERGED_STATUSES: tuple[Status, ...] = tuple(s for s in Status if s.converged)
_CASE_COLOURS = {
    (Gait.WALK, Actuation.RIGID): "tab:blue",
    (Gait.WALK, Actuation.SOFT): "tab:green",
    (Gait.RUN, Actuation.RIGID): "tab:red",
    (Gait.RUN, Actuation.SOFT): "tab:orange",
}


def _rows(table: Any) -> list[dict[str, Any]]:
    if hasattr(table, "to_dict"):
        rows = table.to_dict("records")
    elif isinstance(table, Iterable):
        rows = [dict(r) for r in table]
    else:
        raise VisualizationError(
            f"table must be a pandas DataFrame or an iterable of mappings; got {type(table)}"
        )
    return rows


def _num(value: Any) -> float:
    if value is None or (isinstance(value, str) and value.strip() == ""):
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _select(
    table: Any, statuses: Sequence[str], need: Sequence[str], **equal: Any
) -> list[dict[str, Any]]:
    """Rows with a status in ``statuses``, the given column values, and finite ``need`` columns."""
    rows = _rows(table)
    if rows:
        missing = [c for c in ("status", *need, *equal) if c not in rows[0]]
        if missing:
            raise VisualizationError(
                f"table lacks column(s) {missing}; the schema is {list(TABLE_COLUMNS)}"
            )
    out = []
    for r in rows:
        if str(r["status"]) not in statuses:
            continue
        if any(str(r[k]) != str(v) for k, v in equal.items()):
            continue
        vals = {c: _num(r[c]) for c in need}
        if all(math.isfinite(v) for v in vals.values()):
            out.append({**r, **vals})
    return out


def _values(members: Sequence[Gait | Actuation]) -> tuple[str, ...]:
    return tuple(m.value for m in members)


def _check_case(gait: Gait | str, actuation: Actuation | str) -> tuple[Gait, Actuation]:
    """``(gait, actuation)`` as vocabulary members (VisualizationError for other values)."""
    if gait not in GAITS:
        raise VisualizationError(f"gait must be one of {_values(GAITS)}; got {gait!r}")
    if actuation not in ACTUATIONS:
        raise VisualizationError(
            f"actuation must be one of {_values(ACTUATIONS)}; got {actuation!r}"
        )
    return Gait(gait), Actuation(actuation)


def plot_cot_vs_speed(
    table: Any,
    gait: Gait | str,
    actuation: Actuation | str,
    ax: Axes | None = None,
    statuses: Sequence[str] = CONVERGED_STATUSES,
) -> Axes:
    """CoT over forward speed, one curve per clearance f_h (paper Fig. 5).

    Args:
        table: study table (see the module schema).
        gait: ``"walk"`` or ``"run"``.
        actuation: ``"rigid"`` or ``"soft"``.
        ax: where to draw (None: a new figure).
        statuses: statuses counted as solved.

    Returns:
        The Axes, with one ``Line2D`` per clearance that has a solved case, sorted by clearance.
    """
    gait, actuation = _check_case(gait, actuation)
    ax = axes_or_new(ax)
    rows = _select(table, statuses, ("speed", "clearance", "cot"), gait=gait, actuation=actuation)
    if not rows:
        raise VisualizationError(f"no solved case of {actuation} {gait} in the table")
    clearances = sorted({r["clearance"] for r in rows})
    colours = matplotlib.colormaps["viridis"](np.linspace(0.0, 0.85, len(clearances)))
    for colour, fh in zip(colours, clearances, strict=True):
        pts = sorted((r["speed"], r["cot"]) for r in rows if r["clearance"] == fh)
        v, c = np.array(pts).T
        ax.plot(v, c, "-o", color=colour, ms=3.5, label=f"$f_h$ = {fh:g} m")
    ax.set_xlabel("forward speed v [m/s]")
    ax.set_ylabel("CoT [-]")
    ax.set_title(f"{actuation.capitalize()} {gait}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return ax


def _best_over_clearance(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """For each speed, the row of minimum CoT over clearance."""
    best: dict[float, dict[str, Any]] = {}
    for r in rows:
        v = r["speed"]
        if v not in best or r["cot"] < best[v]["cot"]:
            best[v] = r
    return [best[v] for v in sorted(best)]


def plot_best_cot(
    table: Any, ax: Axes | None = None, statuses: Sequence[str] = CONVERGED_STATUSES
) -> Axes:
    """Best CoT over clearance at each speed, one curve per (gait, actuation) (paper Fig. 6).

    Curves in the order rigid walk, soft walk, rigid run, soft run, for the cases present.
    """
    ax = axes_or_new(ax)
    drawn = 0
    for gait in GAITS:
        for actuation in ACTUATIONS:
            rows = _select(
                table, statuses, ("speed", "clearance", "cot"), gait=gait, actuation=actuation
            )
            if not rows:
                continue
            best = _best_over_clearance(rows)
            v = [r["speed"] for r in best]
            c = [r["cot"] for r in best]
            ax.plot(
                v,
                c,
                "-o" if gait is Gait.WALK else "--s",
                color=_CASE_COLOURS[(gait, actuation)],
                ms=3.5,
                label=f"{actuation.capitalize()} {gait.capitalize()}",
            )
            drawn += 1
    if drawn == 0:
        raise VisualizationError("no solved case in the table")
    ax.set_xlabel("forward speed v [m/s]")
    ax.set_ylabel("best CoT over $f_h$ [-]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return ax


def plot_kzz_vs_speed(
    records: Any,
    ax: Axes | None = None,
    actuation: Actuation | str = Actuation.SOFT,
    clearance: float | None = 0.01,
    gaits: Sequence[Gait | str] = GAITS,
    statuses: Sequence[str] = CONVERGED_STATUSES,
) -> Axes:
    """Vertical stiffness K_zz of the stance leg over speed (paper Fig. 7, eq. (15)).

    One curve of ``kzz_mean`` per gait, with a band from ``kzz_min`` to ``kzz_max``, on a
    logarithmic axis (walking and running differ by orders of magnitude in the paper).

    Args:
        records: study table (see the module schema).
        ax: where to draw (None: a new figure).
        actuation: actuation of the cases shown (K_zz is a property of the soft legs).
        clearance: f_h [m] of the cases shown (the paper uses 0.01 m); None takes at each speed
            the clearance of lowest CoT.
        gaits: gaits to draw, in order.
        statuses: statuses counted as solved.

    Returns:
        The Axes, with one ``Line2D`` and one band per gait that has data.
    """
    ax = axes_or_new(ax)
    drawn = 0
    need = ("speed", "clearance", "cot", "kzz_mean", "kzz_min", "kzz_max")
    for gait in gaits:
        gait, actuation = _check_case(gait, actuation)
        rows = _select(records, statuses, need, gait=gait, actuation=actuation)
        if clearance is None:
            rows = _best_over_clearance(rows)
        else:
            rows = sorted(
                (r for r in rows if abs(r["clearance"] - clearance) <= 1e-9),
                key=lambda r: r["speed"],
            )
        if not rows:
            continue
        v = np.array([r["speed"] for r in rows])
        mean = np.array([r["kzz_mean"] for r in rows])
        lo = np.array([r["kzz_min"] for r in rows])
        hi = np.array([r["kzz_max"] for r in rows])
        colour = _CASE_COLOURS[(gait, actuation)]
        ax.fill_between(v, lo, hi, color=colour, alpha=0.2, lw=0)
        ax.plot(v, mean, "-o", color=colour, ms=3.5, label=f"{gait}: mean, band min-max")
        drawn += 1
    if drawn == 0:
        which = "the best clearance" if clearance is None else f"f_h = {clearance} m"
        raise VisualizationError(f"no solved {actuation} case with K_zz data at {which}")
    ax.set_yscale("log")
    ax.set_xlabel("forward speed v [m/s]")
    ax.set_ylabel("$K_{zz}$ of the stance leg [N/m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    return ax
