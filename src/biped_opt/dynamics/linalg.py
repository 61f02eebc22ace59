"""Small symbolic linear algebra for symmetric positive-definite systems (CasADi SX).

A dense LDL^T factorisation written out entry by entry keeps the expression graph small (no
pivoting, no square roots) and exploits structural zeros: CasADi SX drops products by the
constant 0, so the branch-induced sparsity of a mass matrix survives.
"""

from __future__ import annotations

import casadi as ca

SX = ca.SX


def ldl(A: SX) -> tuple[list[list[SX]], list[SX]]:
    """LDL^T of a symmetric positive-definite SX matrix: (L as rows of SX scalars, diagonal D)."""
    n = A.shape[0]
    L: list[list[SX]] = [[SX(0)] * n for _ in range(n)]
    D: list[SX] = [SX(0)] * n
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s = s - L[j][k] * L[j][k] * D[k]
        D[j] = s
        inv = 1 / s
        L[j][j] = SX(1)
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t = t - L[i][k] * L[j][k] * D[k]
            L[i][j] = t * inv
    return L, D


def ldl_solve(L: list[list[SX]], D: list[SX], B: SX) -> SX:
    """Solve (L D L^T) X = B for X, B of shape (n, r)."""
    n = len(D)
    r = B.shape[1]
    cols = []
    for c in range(r):
        y = [SX(0)] * n
        for i in range(n):
            t = B[i, c]
            for k in range(i):
                t = t - L[i][k] * y[k]
            y[i] = t
        z = [y[i] / D[i] for i in range(n)]
        x = [SX(0)] * n
        for i in reversed(range(n)):
            t = z[i]
            for k in range(i + 1, n):
                t = t - L[k][i] * x[k]
            x[i] = t
        cols.append(ca.vertcat(*x))
    return ca.horzcat(*cols) if cols else SX(n, 0)


def spd_solve(A: SX, B: SX) -> SX:
    """X = A^-1 B for a symmetric positive-definite A."""
    L, D = ldl(A)
    return ldl_solve(L, D, B)


def kkt_solve(M: SX, J: SX, rhs_dyn: SX, rhs_con: SX) -> tuple[SX, SX]:
    """Solve ``M x - J^T y = rhs_dyn``, ``J x = rhs_con`` for (x, y) by the Schur complement.

    ``M`` (n x n) symmetric positive definite, ``J`` (m x n) full row rank.  Only the lower
    triangles of ``M`` and of ``J M^-1 J^T`` are read.
    ``y = (J M^-1 J^T)^-1 (rhs_con - J M^-1 rhs_dyn)``, ``x = M^-1 (rhs_dyn + J^T y)``.
    """
    L, D = ldl(M)
    x_free = ldl_solve(L, D, rhs_dyn)
    m = J.shape[0]
    if m == 0:
        return x_free, SX(0, 1)
    MinvJT = ldl_solve(L, D, J.T)
    delassus = ca.mtimes(J, MinvJT)
    y = spd_solve(delassus, rhs_con - ca.mtimes(J, x_free))
    x = x_free + ca.mtimes(MinvJT, y)
    return x, y
