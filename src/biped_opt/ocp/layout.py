"""Layout of a transcribed NLP's decision vector and constraint rows: named blocks."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from biped_opt.ocp.problem import Phase

__all__ = ["Block", "ConstraintBlock", "PhaseLayout", "VariableBlock"]


class Block(str, Enum):
    """Names of the variable blocks of the decision vector."""

    X = "x"
    XC = "xc"
    Z = "z"
    U = "u"
    DURATION = "duration"
    IMPULSE = "impulse"
    PARAMETER = "parameter"


@dataclass(frozen=True, eq=False)
class VariableBlock:
    """One named block of the decision vector (compared and hashed by identity, so a block
    can key a mapping such as the one :meth:`~biped_opt.ocp.nlp.NLP.fixed` takes).

    Attributes:
        owner: name of the phase, transition or parameter owning it.
        block: which :class:`Block`.
        indices: indices into the decision vector, numpy shape (nodes..., size).
        tau: normalised phase time of each node (x: (N+1,), xc/z: (N, c), u: interval
            midpoints (N,)); None for duration / impulse / parameter.
    """

    owner: str
    block: Block
    indices: np.ndarray
    tau: np.ndarray | None = None

    @property
    def size(self) -> int:
        """Number of scalar decision variables in the block."""
        return int(self.indices.size)


@dataclass(frozen=True)
class ConstraintBlock:
    """A named group of rows of g: ``lbg[rows] <= g[rows] <= ubg[rows]``."""

    name: str
    owner: str
    rows: slice
    equality: bool

    @property
    def size(self) -> int:
        """Number of rows."""
        return self.rows.stop - self.rows.start


@dataclass
class PhaseLayout:
    """The variable blocks of one phase (``duration`` None for a fixed duration)."""

    phase: Phase
    x: VariableBlock
    xc: VariableBlock
    z: VariableBlock
    u: VariableBlock
    duration: VariableBlock | None
