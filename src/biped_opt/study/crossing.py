"""Crossings of two piecewise linear CoT curves: the transition speeds of section 3.2.

A curve is given by its (finite) samples ``(speeds [m/s], values)``; it is linear in between.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from biped_opt.errors import ProblemDefinitionError

__all__ = ["first_crossing_speed", "transition_speed"]


def _clean_curve(speeds: Sequence[float], values: Sequence[float], name: str):
    s = np.asarray(speeds, dtype=float).ravel()
    y = np.asarray(values, dtype=float).ravel()
    if s.shape != y.shape:
        raise ProblemDefinitionError(
            f"curve {name}: {s.size} speeds but {y.size} values; give one value per speed"
        )
    keep = np.isfinite(s) & np.isfinite(y)
    s, y = s[keep], y[keep]
    order = np.argsort(s, kind="stable")
    s, y = s[order], y[order]
    if s.size > 1 and np.any(np.diff(s) == 0.0):
        raise ProblemDefinitionError(
            f"curve {name} has repeated speeds {sorted(set(s[:-1][np.diff(s) == 0.0]))}; "
            "give one value per speed"
        )
    return s, y


def _difference_on_common_range(speeds_a, values_a, speeds_b, values_b):
    """(v, d): the union of both curves' sample speeds on their common range and b(v) - a(v)
    there (piecewise linear curves); None when the ranges overlap in at most one point."""
    sa, ya = _clean_curve(speeds_a, values_a, "a")
    sb, yb = _clean_curve(speeds_b, values_b, "b")
    if sa.size == 0 or sb.size == 0:
        return None
    lo, hi = max(sa[0], sb[0]), min(sa[-1], sb[-1])
    if not lo < hi:
        return None
    v = np.union1d(sa, sb)
    v = np.union1d(v[(v >= lo) & (v <= hi)], [lo, hi])
    return v, np.interp(v, sb, yb) - np.interp(v, sa, ya)


def transition_speed(
    speeds_a: Sequence[float],
    values_a: Sequence[float],
    speeds_b: Sequence[float],
    values_b: Sequence[float],
) -> float | None:
    """The speed from which curve b stays below curve a [m/s], or None.

    Both curves are piecewise linear through their (finite) samples.  On the common speed range
    [v_lo, v_hi] (the overlap of both curves' ranges) the difference d(v) = b(v) - a(v) is
    evaluated at the union of both curves' sample speeds; it is linear in between.  The result
    is the lowest speed v* in [v_lo, v_hi] with d(v) < 0 for every v in (v*, v_hi]: with i the
    last sample where d >= 0, v* = v_i + d_i / (d_i - d_{i+1}) (v_{i+1} - v_i), the zero of the
    linear interpolation (v* = v_i when d_i = 0, a crossing exactly at a sample speed).  For a
    single crossing this is where b drops below a; with several, the last drop.

    Returns None (no crossing within the common range) when the ranges do not overlap in more
    than one point, when b is below a throughout, or when b is not below a at v_hi.
    """
    diff = _difference_on_common_range(speeds_a, values_a, speeds_b, values_b)
    if diff is None:
        return None
    v, d = diff
    not_below = np.flatnonzero(d >= 0.0)
    if not_below.size == 0:
        return None
    i = int(not_below[-1])
    if i == v.size - 1:
        return None
    return float(v[i] + d[i] / (d[i] - d[i + 1]) * (v[i + 1] - v[i]))


def first_crossing_speed(
    speeds_a: Sequence[float],
    values_a: Sequence[float],
    speeds_b: Sequence[float],
    values_b: Sequence[float],
) -> float | None:
    """The lowest speed at which curve b drops below curve a [m/s], or None.

    Same curves and common range as :func:`transition_speed`; d(v) = b(v) - a(v) piecewise
    linear.  The result is the zero of the linear interpolation at the first sign change of d
    from >= 0 to < 0, scanning up in speed.  None when b is below a already at the low end of
    the common range (no crossing: b is cheaper throughout, or from below the range), when d
    never becomes negative, or when the ranges do not overlap in more than one point.
    """
    diff = _difference_on_common_range(speeds_a, values_a, speeds_b, values_b)
    if diff is None:
        return None
    v, d = diff
    if d[0] < 0.0:
        return None
    for i in range(v.size - 1):
        if d[i] >= 0.0 > d[i + 1]:
            return float(v[i] + d[i] / (d[i] - d[i + 1]) * (v[i + 1] - v[i]))
    return None
