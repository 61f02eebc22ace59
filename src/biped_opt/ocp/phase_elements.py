"""Elements (:mod:`biped_opt.ocp.elements`) of one transcribed phase: the collocation interval
(dynamics, continuity and cost of eq. (12)) and the path constraints (eq. (11)).

Each element function takes the raw decision variables of one instance and recomputes what the
transcription feeds the phase functions (step h = T / N, row scale T / T_guess, algebraic
values extrapolated to a boundary node), so its value equals the corresponding rows of g.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from biped_opt.ocp.elements import Element, make_element

__all__ = ["interval_element", "path_elements"]


def interval_element(
    fint: ca.Function,
    lay: Any,
    n: int,
    p_index: np.ndarray,
    const_index: tuple[int, int | None],
    rows: tuple[int, int],
    fixed_duration: float | None,
) -> Element:
    """The interval function ``fint`` (xk, xc, zc, uk, xk1, h, scale, p) -> (res, cont, cost)
    as an element over the phase's N intervals.

    Args:
        fint: the SX interval function of the transcription.
        lay: the phase's variable blocks (x, xc, z, u, duration).
        n: number of intervals.
        p_index: decision-variable indices of the static parameters p.
        const_index: index in c of the objective scale and of 1 / T_guess (None: fixed T).
        rows: first row of the phase's dynamics block and of its continuity block.
        fixed_duration: the duration [s] when it is not a decision variable.
    """
    nx, c = lay.x.indices.shape[1], lay.xc.indices.shape[1]
    nz, nu = lay.z.indices.shape[2], lay.u.indices.shape[1]
    free = lay.duration is not None
    sizes = [nx, nx * c, nz * c, nu, nx, int(free), p_index.size]
    a = ca.SX.sym("a", sum(sizes))
    b = ca.SX.sym("b", 2 if free else 1)
    xk, xc, zc, uk, xk1, dur, p = ca.vertsplit(a, np.cumsum([0, *sizes]).tolist())
    if free:
        h, scale = dur / n, dur * b[1]
    else:
        h, scale = ca.SX(float(fixed_duration) / n), ca.SX(1.0)
    res, cont, cost = fint(xk, ca.reshape(xc, nx, c), ca.reshape(zc, nz, c), uk, xk1, h, scale, p)
    fn = ca.Function(
        fint.name(), [a, b], [ca.vertcat(ca.vec(res), cont), b[0] * cost], ["a", "b"], ["g", "f"]
    )
    nr = res.numel()
    w_rows, c_rows, g_rows = [], [], []
    for k in range(n):
        parts = [lay.x.indices[k], lay.xc.indices[k], lay.z.indices[k], lay.u.indices[k]]
        parts += [lay.x.indices[k + 1]]
        if free:
            parts.append(lay.duration.indices)
        w_rows.append(np.concatenate([np.ravel(v) for v in parts] + [p_index]))
        c_rows.append([i for i in const_index if i is not None])
        g_rows.append(
            np.concatenate([rows[0] + k * nr + np.arange(nr), rows[1] + k * nx + np.arange(nx)])
        )
    return make_element(fint.name(), fn, w_rows, c_rows, g_rows)


def _point_function(name: str, pc_fn: ca.Function, nx: int, nu: int, nz: int, weights) -> Any:
    """``pc_fn(x, u, z, p)`` as an element function; with ``weights`` (c,) the z part of ``a``
    is the interval's c algebraic columns, extrapolated with these weights."""
    nzin = nz if weights is None else nz * len(weights)
    n_p = pc_fn.size1_in(3)
    sizes = [nx, nu, nzin, n_p]
    a = ca.SX.sym("a", sum(sizes))
    x, u, z, p = ca.vertsplit(a, np.cumsum([0, *sizes]).tolist())
    if weights is not None:
        z = ca.mtimes(ca.reshape(z, nz, len(weights)), ca.DM(weights))
    b = ca.SX.sym("b", 0)
    return ca.Function(name, [a, b], [pc_fn(x, u, z, p), ca.SX(1, 1)], ["a", "b"], ["g", "f"])


def path_elements(
    name: str,
    pc_fn: ca.Function,
    lay: Any,
    cols: np.ndarray,
    nodes: list[int],
    weights: tuple[np.ndarray, np.ndarray],
    p_index: np.ndarray,
    first_row: int,
) -> list[Element]:
    """A path constraint at the collocation columns ``cols`` (k * c + j) and then at the
    boundary nodes ``nodes`` (k in 0..N), in the transcription's row order.

    ``weights``: the algebraic extrapolation to the start (k < N) and the end (k = N) of an
    interval."""
    nx, c = lay.x.indices.shape[1], lay.xc.indices.shape[1]
    nz, nu = lay.z.indices.shape[2], lay.u.indices.shape[1]
    n = lay.u.indices.shape[0]
    m = pc_fn.size1_out(0)
    out = []
    inst = 0
    w_rows, g_rows = [], []
    for col in cols:
        k, j = divmod(int(col), c)
        w_rows.append(
            np.concatenate([lay.xc.indices[k, j], lay.u.indices[k], lay.z.indices[k, j], p_index])
        )
        g_rows.append(first_row + inst * m + np.arange(m))
        inst += 1
    if w_rows:
        fn = _point_function(name, pc_fn, nx, nu, nz, None)
        out.append(make_element(name, fn, w_rows, [np.zeros(0)] * len(w_rows), g_rows))
    for end in (False, True):
        w_rows, g_rows = [], []
        for t, k in enumerate(nodes):
            if (k == n) != end:
                continue
            kz = min(k, n - 1)
            w_rows.append(
                np.concatenate(
                    [lay.x.indices[k], lay.u.indices[kz], lay.z.indices[kz].ravel(), p_index]
                )
            )
            g_rows.append(first_row + (inst + t) * m + np.arange(m))
        if w_rows:
            fn = _point_function(f"{name}_node", pc_fn, nx, nu, nz, weights[int(end)])
            out.append(
                make_element(f"{name}_node", fn, w_rows, [np.zeros(0)] * len(w_rows), g_rows)
            )
    return out
