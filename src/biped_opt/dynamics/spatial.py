"""Spatial algebra on CasADi SX for the builtin backend: 6-vectors ``(linear; angular)`` in world
coordinates at the world origin (Featherstone, *Rigid Body Dynamics Algorithms*, 2008)."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

SX = ca.SX

AXES = {
    "X": np.array([1.0, 0.0, 0.0]),
    "Y": np.array([0.0, 1.0, 0.0]),
    "Z": np.array([0.0, 0.0, 1.0]),
}
"""Unit coordinate axes by letter."""


def skew(w: SX) -> SX:
    """Skew-symmetric matrix ``[w]x`` with ``[w]x b = w x b``."""
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]),
        ca.horzcat(w[2], 0, -w[0]),
        ca.horzcat(-w[1], w[0], 0),
    )


def rot_axis(axis: np.ndarray, c: SX, s: SX) -> SX:
    """Rotation about a unit ``axis`` by the angle whose cosine/sine are ``c``/``s`` (Rodrigues)."""
    a = np.asarray(axis, dtype=float)
    if np.allclose(a, AXES["X"]):
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if np.allclose(a, AXES["Y"]):
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    if np.allclose(a, AXES["Z"]):
        return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
    k = SX(skew_np(a))
    return SX.eye(3) + s * k + (1 - c) * ca.mtimes(k, k)


def skew_np(w: np.ndarray) -> np.ndarray:
    """:func:`skew` of a numeric 3-vector."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def quat_matrix(x: SX, y: SX, z: SX, w: SX) -> SX:
    """Rotation matrix of the quaternion ``(x, y, z, w)`` (unit quaternion assumed, as Eigen)."""
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def mcross(a: SX, b: SX) -> SX:
    """Spatial motion cross product ``a x b`` of 6-vectors (linear; angular)."""
    v, w = a[0:3], a[3:6]
    v2, w2 = b[0:3], b[3:6]
    return ca.vertcat(ca.cross(w, v2) + ca.cross(v, w2), ca.cross(w, w2))


def fcross(a: SX, f: SX) -> SX:
    """Spatial force cross product ``a x* f`` (motion a, force f; both (linear; angular))."""
    v, w = a[0:3], a[3:6]
    lin, ang = f[0:3], f[3:6]
    return ca.vertcat(ca.cross(w, lin), ca.cross(w, ang) + ca.cross(v, lin))


@dataclass
class BodyInertia:
    """Spatial inertia about the world origin: mass [kg], first moment h = m c [kg m], and the
    rotational inertia about the origin Ibar [kg m^2]."""

    mass: float | SX
    h: SX
    ibar: SX

    def apply(self, m: SX) -> SX:
        v, w = m[0:3], m[3:6]
        f = self.mass * v - ca.cross(self.h, w)
        n = ca.cross(self.h, v) + ca.mtimes(self.ibar, w)
        return ca.vertcat(f, n)

    def matrix(self) -> SX:
        hx = skew(self.h)
        return ca.vertcat(
            ca.horzcat(self.mass * SX.eye(3), -hx),
            ca.horzcat(hx, self.ibar),
        )

    def __add__(self, other: BodyInertia) -> BodyInertia:
        return BodyInertia(self.mass + other.mass, self.h + other.h, self.ibar + other.ibar)
