"""Where each block of a state vector sits: the one decoder of ``x`` in the package.

Rigid actuation (eq. (1)-(2)): ``x = [q, v]``.  Series-elastic actuation (eq. (3)):
``x = [q, theta, v, dtheta]`` with ``theta`` the motor positions [rad] and ``dtheta`` their
rates [rad/s].  A state derivative has the same layout.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["StateLayout"]


@dataclass(frozen=True)
class StateLayout:
    """Sizes and slices of the state blocks.

    Attributes:
        nq: configuration size.
        nv: velocity size.
        na: number of actuators.
        elastic: whether the motor states ``theta``, ``dtheta`` follow ``q`` and ``v``.
    """

    nq: int
    nv: int
    na: int
    elastic: bool

    @property
    def nx(self) -> int:
        """State size."""
        return self.nq + self.nv + (2 * self.na if self.elastic else 0)

    @property
    def q(self) -> slice:
        return slice(0, self.nq)

    @property
    def theta(self) -> slice | None:
        return slice(self.nq, self.nq + self.na) if self.elastic else None

    @property
    def v(self) -> slice:
        start = self.nq + (self.na if self.elastic else 0)
        return slice(start, start + self.nv)

    @property
    def dtheta(self) -> slice | None:
        if not self.elastic:
            return None
        start = self.nq + self.na + self.nv
        return slice(start, start + self.na)

    def blocks(self) -> dict[str, slice]:
        """The blocks present, in state order (``q, v`` or ``q, theta, v, dtheta``)."""
        names = ("q", "theta", "v", "dtheta") if self.elastic else ("q", "v")
        return {n: getattr(self, n) for n in names}

    def take(self, x: Any, name: str) -> Any:
        """Block ``name`` of ``x``: the last axis of a numpy array, the rows of a casadi vector
        (None for a motor block of a rigid layout)."""
        sl = getattr(self, name)
        if sl is None:
            return None
        return x[..., sl] if isinstance(x, np.ndarray) else x[sl]

    def split(self, x: Any) -> dict[str, Any]:
        """All present blocks of ``x`` by name (see :meth:`take`)."""
        return {n: self.take(x, n) for n in self.blocks()}
