"""Collocation method objects: points, Lagrange coefficients and quadrature (paper eq. (12))."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import casadi as ca
import numpy as np

from biped_opt.errors import ProblemDefinitionError

__all__ = ["DirectCollocation", "Graph", "Scheme", "lagrange_matrix"]


class Scheme(Enum):
    """Collocation point family."""

    RADAU = "radau"  #: Radau IIA points, last point at the interval end (order 2c - 1)
    LEGENDRE = "legendre"  #: Gauss-Legendre points, interior (order 2c)


class Graph(Enum):
    """Symbolic type of the top-level NLP expression graph."""

    #: MX top level calling mapped SX interval functions (cheap to build; expand in the solver)
    MX = "mx"
    #: SX throughout (everything inlined at build time)
    SX = "sx"


def lagrange_matrix(nodes: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Values of the Lagrange basis through ``nodes`` at the points ``at``: shape (len(at), n)."""
    nodes = np.asarray(nodes, dtype=float)
    at = np.atleast_1d(np.asarray(at, dtype=float))
    out = np.ones((at.size, nodes.size))
    for j, tj in enumerate(nodes):
        for m, tm in enumerate(nodes):
            if m != j:
                out[:, j] *= (at - tm) / (tj - tm)
    return out


def _lagrange_derivative(nodes: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Derivatives of the Lagrange basis through ``nodes`` at ``at``: shape (len(at), n)."""
    n = nodes.size
    out = np.zeros((at.size, n))
    for j in range(n):
        coeffs = np.poly1d([1.0])
        for m in range(n):
            if m != j:
                coeffs *= np.poly1d([1.0, -nodes[m]]) / (nodes[j] - nodes[m])
        out[:, j] = np.polyder(coeffs)(at)
    return out


def _lagrange_integral(nodes: np.ndarray) -> np.ndarray:
    """Integrals over [0, 1] of the Lagrange basis through ``nodes``: shape (n,)."""
    n = nodes.size
    out = np.zeros(n)
    for j in range(n):
        coeffs = np.poly1d([1.0])
        for m in range(n):
            if m != j:
                coeffs *= np.poly1d([1.0, -nodes[m]]) / (nodes[j] - nodes[m])
        integ = np.polyint(coeffs)
        out[j] = integ(1.0) - integ(0.0)
    return out


@dataclass(frozen=True)
class DirectCollocation:
    """Direct collocation of degree c on a uniform mesh (eq. (12)).

    On each interval ``[t_k, t_k + h]`` the state is the degree-c polynomial through the interval
    start state ``x_k`` (at tau = 0) and the c collocation states ``x_{k,j}`` (at tau_j); controls
    are constant per interval; algebraic variables live at the collocation points.

    Attributes:
        degree: c in 1..9 (casadi supports up to 9; 1..5 are tested).
        scheme: :class:`Scheme`.
        graph: :class:`Graph`, symbolic type of the NLP.
    """

    degree: int = 3
    scheme: Scheme = Scheme.RADAU
    graph: Graph = Graph.MX
    # derived coefficient arrays (not part of the constructor)
    tau: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.scheme, Scheme):
            raise ProblemDefinitionError(
                f"scheme must be a Scheme member ({[s.name for s in Scheme]}), got {self.scheme!r}"
            )
        if not isinstance(self.graph, Graph):
            raise ProblemDefinitionError(
                f"graph must be a Graph member ({[g.name for g in Graph]}), got {self.graph!r}"
            )
        if int(self.degree) != self.degree or not 1 <= self.degree <= 9:
            raise ProblemDefinitionError(f"degree must be an integer in 1..9, got {self.degree}")
        tau = np.array(ca.collocation_points(int(self.degree), self.scheme.value), dtype=float)
        object.__setattr__(self, "tau", tau)

    @property
    def nodes(self) -> np.ndarray:
        """The c + 1 interpolation nodes [0, tau_1, ..., tau_c] in normalised interval time."""
        return np.concatenate([[0.0], self.tau])

    @property
    def derivative_matrix(self) -> np.ndarray:
        """``C`` (c+1, c): ``dx/dtau(tau_j) = sum_i C[i, j] x_i`` with x_0 the start state."""
        return _lagrange_derivative(self.nodes, self.tau).T

    @property
    def end_weights(self) -> np.ndarray:
        """``D`` (c+1,): ``x(1) = sum_i D[i] x_i``."""
        return lagrange_matrix(self.nodes, np.array([1.0]))[0]

    @property
    def quadrature_weights(self) -> np.ndarray:
        """``B`` (c,): ``int_0^1 f dtau ~ sum_j B[j] f(tau_j)`` (Gauss / Radau quadrature)."""
        return _lagrange_integral(self.tau)

    @property
    def endpoint_coincides(self) -> bool:
        """True when the last collocation point is the interval end (Radau)."""
        return bool(abs(self.tau[-1] - 1.0) < 1e-14)

    def algebraic_extrapolation(self, at: float) -> np.ndarray:
        """Weights (c,) of the Lagrange polynomial through the collocation points at ``at``."""
        return lagrange_matrix(self.tau, np.array([at]))[0]

    def stability_function(self, z: complex | np.ndarray) -> np.ndarray:
        """R(z) of the scheme: one interval of ``x' = lambda x`` from x = 1 with ``z = lambda h``.

        The collocation equations ``sum_i C[i, j] x_i = z x_j`` (j = 1..c, x_0 = 1) are solved
        and the polynomial is evaluated at the interval end.  Radau gives the (c-1, c) and
        Legendre the (c, c) Pade approximant of exp(z).
        """
        zs = np.atleast_1d(np.asarray(z, dtype=complex))
        C = self.derivative_matrix
        D = self.end_weights
        out = np.empty(zs.shape, dtype=complex)
        for n, zn in enumerate(zs):
            A = C[1:, :].T - zn * np.eye(self.degree)
            x = np.linalg.solve(A, -C[0, :])
            out[n] = D[0] + D[1:] @ x
        return out

    def resolved_step(self, tolerance: float) -> float:
        """Largest ``omega h`` [rad] up to which an undamped oscillation of angular frequency
        omega is advanced over one interval with a relative error ``|R(i omega h) - e^(i omega h)|``
        of at most ``tolerance`` [-]."""
        if not 0.0 < tolerance < 1.0:
            raise ProblemDefinitionError(f"tolerance must be in (0, 1), got {tolerance}")
        ys = np.linspace(1e-3, 20.0, 4001)
        err = np.abs(self.stability_function(1j * ys) - np.exp(1j * ys))
        bad = np.nonzero(err > tolerance)[0]
        if bad.size == 0:
            return float(ys[-1])
        lo, hi = (ys[bad[0] - 1] if bad[0] > 0 else 0.0), ys[bad[0]]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            e = abs(self.stability_function(1j * mid)[0] - np.exp(1j * mid))
            lo, hi = (mid, hi) if e <= tolerance else (lo, mid)
        return float(lo)
