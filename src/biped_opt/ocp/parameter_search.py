"""A bounded quasi-Newton search on a few parameters of an NLP, by inner solves at fixed values.

The value function ``J*(x)`` of an NLP whose parameters ``x`` (e.g. spring stiffnesses, a
switching time) are fixed is minimised over ``x``: each evaluation is an inner solve with ``x``
fixed by its bounds, and the gradient ``dJ*/dx`` is read from the multipliers of those bounds
(envelope theorem), so no derivative of the inner solve is needed.  A point where the gradient
vanishes (or points out of a bound the parameter sits on) is a KKT point of the NLP with ``x``
free: with ``|dJ*/dx_i| <= tol`` its dual infeasibility in ``x`` is within IPOPT's own
optimality tolerance, and the inner solve supplies the rest of the KKT conditions.

The steps are taken in coordinates in which the parameters are of order one: ``z = log x`` for a
positive parameter (a relative change), ``z = log(t / (T - t))`` for a time ``t`` within a total
``T`` (the ratio of the two phase durations).  A BFGS model of ``J*(z)`` (steepest descent scaled
to the trust radius until the first curvature pair) gives the step, clipped to the radius in the
max-norm and to the bounds; the radius doubles after a step that the model predicted well and
shrinks to a quarter of the step after one that raised the cost or failed to solve.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

__all__ = ["Coordinate", "SearchOutcome", "SearchSettings", "minimise_value_function"]


@dataclass(frozen=True)
class Coordinate:
    """How one parameter is stepped: ``"log"`` (positive; z = log x), ``"ratio"`` (a time
    within ``total``; z = log(x / (total - x))) or ``"linear"`` (z = x / total)."""

    kind: Literal["log", "ratio", "linear"] = "log"
    total: float = 1.0

    def to_z(self, x: float) -> float:
        """The step coordinate of ``x``."""
        if self.kind == "log":
            return float(np.log(x))
        if self.kind == "linear":
            return float(x / self.total)
        return float(np.log(x / (self.total - x)))

    def to_x(self, z: float) -> float:
        """The parameter at step coordinate ``z``."""
        if self.kind == "log":
            return float(np.exp(z))
        if self.kind == "linear":
            return float(z * self.total)
        return float(self.total / (1.0 + np.exp(-z)))

    def dx_dz(self, x: float) -> float:
        """The derivative of the parameter by its step coordinate at ``x``."""
        if self.kind == "log":
            return float(x)
        if self.kind == "linear":
            return float(self.total)
        return float(x * (self.total - x) / self.total)


@dataclass(frozen=True)
class SearchSettings:
    """Budget and trust region of :func:`minimise_value_function`.

    Attributes:
        max_steps: largest number of inner solves after the start's.
        radius: first trust radius in step coordinates (0.1: 10 % of a stiffness) [-].
        max_radius: largest trust radius [-].
        min_radius: the search ends when the radius falls below it [-].
    """

    max_steps: int = 30
    radius: float = 0.1
    max_radius: float = 0.5
    min_radius: float = 1e-4


Evaluation = tuple[float, np.ndarray, Any]
"""An inner solve's (cost, dJ*/dx in the parameters' own units, payload)."""


@dataclass
class SearchOutcome:
    """The best point of a search.

    Attributes:
        x: the parameters [their units].
        cost: ``J*(x)``.
        gradient: ``dJ*/dx`` at ``x`` [cost per parameter unit].
        payload: what the evaluation returned with it (e.g. the inner solution).
        projected_gradient: the largest |dJ*/dx_i| at ``x`` over the parameters not held by a
            bound [cost per parameter unit].
        converged: the projected gradient is within the tolerance.
        steps: inner solves after the start's.
        history: one record per inner solve (x, cost, gradient and projected gradient, accepted;
            cost None for a failed solve).
    """

    x: np.ndarray
    cost: float
    gradient: np.ndarray
    payload: Any
    projected_gradient: float
    converged: bool
    steps: int
    history: list[dict[str, Any]] = field(default_factory=list)


def _damped_bfgs(B: np.ndarray, s: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Powell's damped BFGS update of the model Hessian ``B`` (stays positive definite where
    the value function is concave along the step)."""
    Bs = B @ s
    sBs = float(s @ Bs)
    if sBs <= 0.0:
        return B
    sy = float(s @ y)
    theta = 1.0 if sy >= 0.2 * sBs else 0.8 * sBs / (sBs - sy)
    r = theta * y + (1.0 - theta) * Bs
    return B - np.outer(Bs, Bs) / sBs + np.outer(r, r) / float(s @ r)


def _free(z, g, lo, hi) -> np.ndarray:
    """The coordinates not held by a bound (a bound holds one whose gradient points out)."""
    edge = 1e-9 * np.maximum(1.0, np.abs(z))
    at_lo = (z <= lo + edge) & (g > 0)
    at_hi = (z >= hi - edge) & (g < 0)
    return ~(at_lo | at_hi)


def _projected(gx, z, g, lo, hi) -> float:
    """The largest |dJ*/dx_i| over the coordinates not held by a bound."""
    free = _free(z, g, lo, hi)
    return float(np.max(np.abs(gx[free]))) if np.any(free) else 0.0


def minimise_value_function(
    x0: np.ndarray,
    start: Evaluation,
    evaluate: Callable[[np.ndarray, Any], Evaluation | None],
    lower: np.ndarray,
    upper: np.ndarray,
    coordinates: list[Coordinate],
    tol: float,
    settings: SearchSettings | None = None,
) -> SearchOutcome:
    """Minimise ``J*(x)`` within ``[lower, upper]`` from ``x0`` (module docstring).

    Args:
        x0: the start [the parameters' units].
        start: the evaluation at ``x0`` (cost, gradient, payload).
        evaluate: ``(x, payload of the best point) -> (cost, gradient, payload)``, or None when
            the inner solve failed.
        lower, upper: the parameters' bounds.
        coordinates: one :class:`Coordinate` per parameter.
        tol: the search has converged when every free |dJ*/dx_i| is at most ``tol``.
        settings: budget and trust region.
    """
    settings = settings or SearchSettings()
    x = np.asarray(x0, dtype=float).copy()

    def z_of(v):
        with np.errstate(divide="ignore"):  # a bound at 0 (log) or at the total (ratio): inf
            return np.array([c.to_z(float(vi)) for c, vi in zip(coordinates, v, strict=True)])

    def x_of(z):
        return np.array([c.to_x(float(zi)) for c, zi in zip(coordinates, z, strict=True)])

    def dxdz(v):
        return np.array([c.dx_dz(float(vi)) for c, vi in zip(coordinates, v, strict=True)])

    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    lo, hi = z_of(lower), z_of(upper)
    z = z_of(np.clip(x, lower, upper))
    f, gx, payload = float(start[0]), np.asarray(start[1], dtype=float), start[2]
    g = gx * dxdz(x)
    B: np.ndarray | None = None
    radius = float(settings.radius)
    history: list[dict[str, Any]] = []
    steps = 0

    def note(xv, fv, gxv, pg, accepted) -> None:
        history.append(
            {
                "x": [float(v) for v in xv],
                "cost": None if fv is None else float(fv),
                "gradient": None if gxv is None else [float(v) for v in gxv],
                "projected_gradient": pg,
                "accepted": bool(accepted),
            }
        )

    pg = _projected(gx, z, g, lo, hi)
    note(x, f, gx, pg, True)
    converged = pg <= tol
    while not converged and steps < settings.max_steps and radius >= settings.min_radius:
        free = _free(z, g, lo, hi)
        p = np.zeros_like(z)
        if B is None:
            gf = g[free]
            p[free] = -gf * radius / max(float(np.max(np.abs(gf))), 1e-300)
        else:
            idx = np.flatnonzero(free)
            p[idx] = np.linalg.solve(B[np.ix_(idx, idx)], -g[idx])
        big = float(np.max(np.abs(p))) if p.size else 0.0
        if big > radius:
            p *= radius / big
        z_new = np.clip(z + p, lo, hi)
        p = z_new - z
        if not np.any(np.abs(p) > 1e-12):
            break
        x_new = x_of(z_new)
        steps += 1
        trial = evaluate(x_new, payload)
        if trial is None:
            note(x_new, None, None, None, False)
            radius = 0.25 * float(np.max(np.abs(p)))
            continue
        f_new, gx_new, pay_new = float(trial[0]), np.asarray(trial[1], dtype=float), trial[2]
        g_new = gx_new * dxdz(x_new)
        predicted = float(g @ p) + (0.5 * float(p @ B @ p) if B is not None else 0.0)
        s, y = p, g_new - g
        if B is None:  # the first curvature pair scales the model (steepest descent so far)
            sy = float(s @ y)
            B = np.eye(z.size) * (float(y @ y) / sy if sy > 0 else 1.0 / max(radius, 1e-12))
        B = _damped_bfgs(B, s, y)
        pg_new = _projected(gx_new, z_new, g_new, lo, hi)
        # a stationary trial within round-off of the best cost counts as no worse
        level = f + 1e-12 * max(1.0, abs(f)) if pg_new <= tol else f
        accepted = f_new < level
        if accepted:
            ratio = (f_new - f) / predicted if predicted < 0 else 0.0
            if ratio > 0.75 and float(np.max(np.abs(p))) >= 0.99 * radius:
                radius = min(2.0 * radius, float(settings.max_radius))
            if ratio > 1.25:  # the model is too curved here (e.g. J* concave): longer steps
                B = 0.5 * B
            x, z, f, g, gx, payload, pg = x_new, z_new, f_new, g_new, gx_new, pay_new, pg_new
        else:
            radius = 0.25 * float(np.max(np.abs(p)))
        note(x_new, f_new, gx_new, pg_new, accepted)
        converged = pg <= tol
    return SearchOutcome(x, f, gx, payload, pg, converged, steps, history)
