"""The package's vocabulary: every closed set of names is one enum, defined here once.

All enums derive from ``str`` so that a value read from a file or typed on the command line
compares equal to its member (``Gait("walk") is Gait.WALK``, ``Gait.WALK == "walk"``), and
each has a ``parse`` that turns a bad value into an error listing the valid ones.
"""

from __future__ import annotations

from enum import Enum

from biped_opt.errors import ProblemDefinitionError

__all__ = [
    "Actuation",
    "Backend",
    "FootKind",
    "Gait",
    "RefineOrder",
    "RotorInertia",
    "Status",
    "Vocabulary",
    "is_converged",
]


class Vocabulary(str, Enum):
    """Base of the package's string enums: ``parse`` with a clear error."""

    @classmethod
    def parse(cls, value: object, what: str | None = None):
        """The member named by ``value`` (a member or its string value).

        Raises:
            ProblemDefinitionError: ``value`` is none of the members; the message lists them.
        """
        try:
            return cls(value)
        except ValueError:
            label = what or cls.__name__
            raise ProblemDefinitionError(
                f"unknown {label} {value!r}; valid: {[m.value for m in cls]}"
            ) from None

    def __str__(self) -> str:
        return str(self.value)


class Gait(Vocabulary):
    """The two tasks of the paper: walking (single/double support) and running (flight/single)."""

    WALK = "walk"
    RUN = "run"


class Actuation(Vocabulary):
    """Rigid actuators (eq. (1)-(2)) or series elastic actuators with optimised k (eq. (3))."""

    RIGID = "rigid"
    SOFT = "soft"


class FootKind(Vocabulary):
    """A flat foot (sole frame with heel and toe, a 3-row contact) or a point foot (2 rows)."""

    FLAT = "flat"
    POINT = "point"


class Backend(Vocabulary):
    """Symbolic multibody backend: Pinocchio's ``pinocchio.casadi``, biped_opt's own port, or
    ``AUTO`` (``PINOCCHIO`` when it imports, ``BUILTIN`` otherwise)."""

    AUTO = "auto"
    PINOCCHIO = "pinocchio"
    BUILTIN = "builtin"


class RotorInertia(Vocabulary):
    """Where a rigid actuator's motor inertia ``I_m`` enters the link dynamics (eq. (1)).

    * ``LINK`` (the paper's model, section 2.1): "since in this case the motor output shaft
      rotates rigidly with the link of the robot to which it is connected, its rotational
      inertia is added to that of the link".  ``I_m`` is added to the rotational inertia of the
      body the actuated joint drives, about the joint axis, so it responds to that body's
      absolute angular acceleration.  Right for a direct drive (or an output-side inertia) whose
      rotor turns with the driven link.
    * ``ARMATURE``: ``I_m`` is added to the diagonal of M on the actuated dof
      (``M_jj += I_m``), so it responds to the joint's relative acceleration only.  Right for a
      high-ratio gearbox, where the reflected rotor inertia ``I_rotor N^2`` dominates and the
      rotor spins at N times the joint rate.
    """

    LINK = "link"
    ARMATURE = "armature"


class RefineOrder(Vocabulary):
    """Which resolution a mesh refinement (:mod:`biped_opt.gaits.refine`) raises first.

    * ``DEGREE``: the collocation degree to 5, then twice the intervals of every phase.
    * ``INTERVALS``: twice the intervals of every phase at the given degree.
    * ``AUTO``: ``INTERVALS`` for a series-elastic run, ``DEGREE`` for every other gait (the
      orders that converged on the measured cases, :mod:`biped_opt.gaits.refine`).
    """

    AUTO = "auto"
    DEGREE = "degree"
    INTERVALS = "intervals"


class Status(Vocabulary):
    """Outcome of a solve (from IPOPT's return status)."""

    OPTIMAL = "optimal"
    ACCEPTABLE = "acceptable"
    INFEASIBLE = "infeasible"
    MAX_ITER = "max_iter"
    MAX_TIME = "max_time"
    RESTORATION_FAILED = "restoration_failed"
    SEARCH_DIRECTION_TOO_SMALL = "search_direction_too_small"
    DIVERGING = "diverging"
    INVALID_NUMBER = "invalid_number"
    STALLED = "stalled"
    """Stopped by the stall rule of the solve (:class:`biped_opt.ocp.stall.StallRule`)."""
    FAILED = "failed"

    @classmethod
    def from_ipopt(cls, return_status: str) -> Status:
        """Map IPOPT's ``return_status`` string."""
        return _IPOPT_STATUS.get(return_status, cls.FAILED)

    @property
    def converged(self) -> bool:
        """Whether the solve ended optimal or acceptable (the only statuses with a usable gait)."""
        return self in (Status.OPTIMAL, Status.ACCEPTABLE)


_IPOPT_STATUS = {
    "Solve_Succeeded": Status.OPTIMAL,
    "Solved_To_Acceptable_Level": Status.ACCEPTABLE,
    "Infeasible_Problem_Detected": Status.INFEASIBLE,
    "Maximum_Iterations_Exceeded": Status.MAX_ITER,
    "Maximum_CpuTime_Exceeded": Status.MAX_TIME,
    "Maximum_WallTime_Exceeded": Status.MAX_TIME,
    "Restoration_Failed": Status.RESTORATION_FAILED,
    "Search_Direction_Becomes_Too_Small": Status.SEARCH_DIRECTION_TOO_SMALL,
    "Diverging_Iterates": Status.DIVERGING,
    "Invalid_Number_Detected": Status.INVALID_NUMBER,
}


def is_converged(status: object) -> bool:
    """Whether ``status`` (a :class:`Status` or its string value; anything else: False) is
    optimal or acceptable.  The one definition of "converged" in the package."""
    try:
        return Status(status).converged
    except ValueError:
        return False
