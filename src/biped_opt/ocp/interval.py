"""The residuals and cost of one collocation interval of a phase (paper eq. (12))."""

from __future__ import annotations

import casadi as ca

from biped_opt.ocp.collocation import DirectCollocation
from biped_opt.ocp.problem import Phase

__all__ = ["affine_in_xdot", "interval_function"]


def interval_function(phase: Phase, method: DirectCollocation, n_p: int, sym: type) -> ca.Function:
    """Constraint residuals and cost of one interval (eq. (12)) as a casadi.Function."""
    c = int(method.degree)
    nx, nu, nz = phase.nx, phase.nu, phase.nz
    xk = sym.sym("xk", nx)
    xc = sym.sym("xc", nx, c)
    zc = sym.sym("zc", nz, c)
    uk = sym.sym("uk", nu)
    xk1 = sym.sym("xk1", nx)
    h = sym.sym("h")
    scale = sym.sym("scale")
    p = sym.sym("p", n_p)
    pts = ca.horzcat(xk, xc)  # nx x (c+1)
    dx = ca.mtimes(pts, ca.DM(method.derivative_matrix))  # h * xdot at the points, nx x c
    u_rep = ca.repmat(uk, 1, c)
    affine = affine_in_xdot(phase.dynamics)
    if affine is not None:
        # F(x, xdot) = F0(x) + E(x) xdot, so h F = h F0 + E dx: no 1/h in the NLP (with a free
        # duration the 1/h form has curvature ~ 1/h^3 in h).  Not a cure on its own: with the
        # durations free from the start a rigid (24, 8) walk took 672 iterations in this form
        # and 258 in the 1/h form; the gait solver fixes the durations first (staged_solve).
        f0, e = affine
        cols = []
        for j in range(c):
            args = (xc[:, j], zc[:, j], uk, p)
            cols.append(h * f0(*args) + ca.mtimes(e(*args), dx[:, j]))
        res = scale * ca.horzcat(*cols)
    else:
        res = scale * phase.dynamics.map(c)(xc, dx / h, zc, u_rep, ca.repmat(p, 1, c))
    cont = ca.mtimes(pts, ca.DM(method.end_weights)) - xk1
    if phase.cost is not None:
        lc = phase.cost.map(c)(xc, u_rep, zc, ca.repmat(p, 1, c))  # 1 x c
        cost = h * ca.mtimes(lc, ca.DM(method.quadrature_weights))
    else:
        cost = sym(0)
    return ca.Function(
        f"interval_{phase.name}",
        [xk, xc, zc, uk, xk1, h, scale, p],
        [res, cont, cost],
        ["xk", "xc", "zc", "uk", "xk1", "h", "scale", "p"],
        ["res", "cont", "cost"],
    )


def affine_in_xdot(dynamics: ca.Function) -> tuple[ca.Function, ca.Function] | None:
    """``(F0, E)`` with ``F(x, xdot, z, u, p) = F0(x, z, u, p) + E(x, z, u, p) xdot`` when the
    implicit dynamics are affine in xdot (mechanics always are), else None."""
    x, xd, z, u, p = (
        ca.SX.sym(n, dynamics.size1_in(i)) for i, n in enumerate("x xd z u p".split())
    )
    try:
        r = dynamics(x, xd, z, u, p)
    except Exception:  # noqa: BLE001 - a dynamics not callable on SX: keep the general form
        return None
    e = ca.jacobian(r, xd)
    if ca.depends_on(e, xd):
        return None
    f0 = ca.substitute(r, xd, ca.SX.zeros(xd.shape))
    return (
        ca.Function("F0", [x, z, u, p], [ca.cse(f0)]),
        ca.Function("E", [x, z, u, p], [ca.cse(e)]),
    )
