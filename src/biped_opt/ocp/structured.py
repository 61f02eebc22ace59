"""NLP functions and derivatives assembled from per-element derivatives.

For each :class:`~biped_opt.ocp.elements.Element` the Jacobian of ``g_e`` and the Hessian of
``sigma f_e + lambda_e^T g_e`` with respect to its few variables are generated once as small SX
functions; they are mapped over the element's instances and their values scattered into the
sparsity of the whole NLP by a constant sparse matrix.  The cost of building them does not grow
with the number of intervals, and the functions can be compiled to C in seconds
(:mod:`biped_opt.ocp.codegen`).

The NLP seen by the solver has ``p = [c; D]`` and the row-scaled constraints ``D * g(w, c)``
(see :func:`biped_opt.ocp.solver.row_scaling`), like the solver built from the expanded graph.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.sparse as sps

from biped_opt.ocp.elements import Element

__all__ = ["ElementDerivatives", "NlpFunctions", "element_derivatives", "nlp_functions"]


@dataclass(frozen=True)
class ElementDerivatives:
    """The SX functions of one element (all of ``(a, b)``; ``hess`` also of sigma, lambda).

    ``jac``: non-zeros of dg_e/da in the sparsity ``jac_sp``; ``grad``: df_e/da (dense);
    ``hess``: non-zeros of the upper triangle of the Lagrangian's Hessian (``hess_sp``)."""

    element: Element
    value: ca.Function
    jac: ca.Function
    grad: ca.Function
    hess: ca.Function
    jac_sp: ca.Sparsity
    hess_sp: ca.Sparsity
    has_cost: bool

    def functions(self) -> list[ca.Function]:
        """The four functions, for code generation."""
        return [self.value, self.jac, self.grad, self.hess]


def element_derivatives(element: Element, prefix: str) -> ElementDerivatives:
    """Generate the derivative functions of ``element`` (names start with ``prefix``)."""
    fn = element.function
    a = ca.SX.sym("a", fn.sparsity_in(0))
    b = ca.SX.sym("b", fn.sparsity_in(1))
    g, f = fn(a, b)
    sigma = ca.SX.sym("sigma")
    lam = ca.SX.sym("lam", g.numel())
    jac = ca.jacobian(g, a)
    grad = ca.densify(ca.gradient(f, a))
    hess = ca.triu(ca.hessian(sigma * f + ca.dot(lam, g), a)[0])
    names = ("value", "jac", "grad", "hess")
    value_fn = ca.Function(f"{prefix}_{names[0]}", [a, b], [g, f])
    jac_fn = ca.Function(f"{prefix}_{names[1]}", [a, b], [_nonzeros(jac)])
    grad_fn = ca.Function(f"{prefix}_{names[2]}", [a, b], [grad])
    hess_fn = ca.Function(f"{prefix}_{names[3]}", [a, b, sigma, lam], [_nonzeros(hess)])
    has_cost = f.nnz() > 0 and not f.is_zero()
    return ElementDerivatives(
        element, value_fn, jac_fn, grad_fn, hess_fn, jac.sparsity(), hess.sparsity(), has_cost
    )


def _nonzeros(m: ca.SX) -> ca.SX:
    nz = m.nonzeros()
    return ca.vcat(nz) if nz else ca.SX(0, 1)


@dataclass
class NlpFunctions:
    """What :func:`casadi.nlpsol` needs: the problem expressions and the derivative options."""

    x: ca.MX
    p: ca.MX
    f: ca.MX
    g: ca.MX
    grad_f: ca.Function
    jac_g: ca.Function
    hess_lag: ca.Function


def _gather(v: ca.MX, index: np.ndarray) -> ca.MX:
    """``v`` at ``index`` (instances, k) as a (k x instances) matrix."""
    n, k = index.shape
    if k == 0:
        return ca.MX(0, n)
    return ca.reshape(v[index.reshape(-1).tolist()], k, n)


def _scatter(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]):
    """Sparsity of the triplets and the 0/1 matrix summing the triplet values into its
    non-zeros (column-major order, as casadi stores them)."""
    sp = ca.Sparsity.triplet(shape[0], shape[1], rows.tolist(), cols.tolist())
    if rows.size == 0:
        return sp, None
    lookup = sps.csc_matrix((np.arange(1, sp.nnz() + 1), sp.row(), sp.colind()), shape=shape)
    nz = np.asarray(lookup[rows, cols]).ravel() - 1
    assemble = sps.csc_matrix(
        (np.ones(rows.size), (nz, np.arange(rows.size))), shape=(sp.nnz(), rows.size)
    )
    return sp, ca.DM(assemble)


def _sum_into(assemble, values: list[ca.MX]) -> ca.MX:
    stacked = ca.vertcat(*[ca.vec(v) for v in values])
    return ca.mtimes(assemble, stacked)


@dataclass
class _Parts:
    """The per-element pieces of the NLP functions, in element order: values of g and f (the
    differentiable ones and those for evaluation), and the Jacobian, gradient and Hessian
    values with their global rows and columns."""

    g: list = field(default_factory=list)
    f: list = field(default_factory=list)
    g_eval: list = field(default_factory=list)
    j_vals: list = field(default_factory=list)
    j_rows: list = field(default_factory=list)
    j_cols: list = field(default_factory=list)
    grad_vals: list = field(default_factory=list)
    gr_cols: list = field(default_factory=list)
    h_vals: list = field(default_factory=list)
    h_rows: list = field(default_factory=list)
    h_cols: list = field(default_factory=list)


def _add_element(parts: _Parts, de: ElementDerivatives, x, c, sigma, lam_scaled, use) -> None:
    """Map the element's functions over its instances and note where their values go."""
    el, n = de.element, de.element.instances
    a, b = _gather(x, el.w_index), _gather(c, el.c_index)
    gv, fv = de.value.map(n, "serial")(a, b)  # differentiable: nlpsol derives nlp_grad
    parts.g.append(ca.vec(gv))
    parts.f.append(ca.sum2(fv))
    parts.g_eval.append(ca.vec(use(de.value).map(n, "serial")(a, b)[0]))
    if de.jac_sp.nnz():
        parts.j_vals.append(use(de.jac).map(n, "serial")(a, b))
        r, k = de.jac_sp.get_triplet()
        parts.j_rows.append(el.rows[:, r].reshape(-1))
        parts.j_cols.append(el.w_index[:, k].reshape(-1))
    if de.has_cost:
        parts.grad_vals.append(use(de.grad).map(n, "serial")(a, b))
        parts.gr_cols.append(el.w_index.reshape(-1))
    if de.hess_sp.nnz():
        lam_e = _gather(lam_scaled, el.rows)
        parts.h_vals.append(use(de.hess).map(n, "serial")(a, b, sigma, lam_e))
        r, k = de.hess_sp.get_triplet()
        gi, gj = el.w_index[:, r].reshape(-1), el.w_index[:, k].reshape(-1)
        parts.h_rows.append(np.minimum(gi, gj))
        parts.h_cols.append(np.maximum(gi, gj))


def nlp_functions(
    derivs: list[ElementDerivatives],
    order: np.ndarray,
    n_w: int,
    n_c: int,
    n_g: int,
    compiled: dict[str, ca.Function] | None = None,
) -> NlpFunctions:
    """The NLP's f, g (row-scaled) and the gradient, Jacobian and Hessian functions in
    nlpsol's conventions, from the element functions (``compiled``: replacements by name)."""
    compiled = compiled or {}

    def use(fn: ca.Function) -> ca.Function:
        return compiled.get(fn.name(), fn)

    x = ca.MX.sym("x", n_w)
    p = ca.MX.sym("p", n_c + n_g)
    c, d = p[:n_c], p[n_c:]
    sigma = ca.MX.sym("lam_f")
    lam = ca.MX.sym("lam_g", n_g)
    parts = _Parts()
    lam_scaled = lam * d
    for de in derivs:
        _add_element(parts, de, x, c, sigma, lam_scaled, use)
    g = ca.vertcat(*parts.g)[order.tolist()] if parts.g else ca.MX(0, 1)
    f = ca.densify(ca.sum1(ca.vertcat(*parts.f))) if parts.f else ca.MX.zeros(1)
    g_scaled = g * d
    g_fast = ca.vertcat(*parts.g_eval)[order.tolist()] * d if parts.g_eval else g_scaled
    j_sp, j_asm = _scatter(_cat(parts.j_rows), _cat(parts.j_cols), (n_g, n_w))
    jac_nz = _sum_into(j_asm, parts.j_vals) if j_asm is not None else ca.MX(0, 1)
    jac_nz = jac_nz * d[list(j_sp.row())] if j_sp.nnz() else jac_nz
    jac = ca.MX(j_sp, jac_nz) if j_sp.nnz() else ca.MX(n_g, n_w)
    gcols = _cat(parts.gr_cols)
    _, gr_asm = _scatter(gcols, np.zeros_like(gcols), (n_w, 1))
    grad = ca.MX.zeros(n_w, 1)
    if gr_asm is not None:
        gsp = ca.Sparsity.triplet(n_w, 1, gcols.tolist(), [0] * gcols.size)
        grad = ca.densify(ca.MX(gsp, _sum_into(gr_asm, parts.grad_vals)))
    h_sp, h_asm = _scatter(_cat(parts.h_rows), _cat(parts.h_cols), (n_w, n_w))
    hess = ca.MX(h_sp, _sum_into(h_asm, parts.h_vals)) if h_asm is not None else ca.MX(n_w, n_w)
    return NlpFunctions(
        x=x,
        p=p,
        f=f,
        g=g_scaled,
        grad_f=ca.Function("nlp_grad_f", [x, p], [f, grad], ["x", "p"], ["f", "grad_f_x"]),
        jac_g=ca.Function("nlp_jac_g", [x, p], [g_fast, jac], ["x", "p"], ["g", "jac_g_x"]),
        hess_lag=ca.Function(
            "nlp_hess_l",
            [x, p, sigma, lam],
            [hess],
            ["x", "p", "lam_f", "lam_g"],
            ["triu_hess_gamma_x_x"],
        ),
    )


def _cat(parts: list[np.ndarray]) -> np.ndarray:
    return np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, dtype=np.int64)
