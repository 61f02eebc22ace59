"""Exception hierarchy of biped_opt.

Every error says what was wrong with the input and, where it can, what would be valid.
"""

from __future__ import annotations

from collections.abc import Iterable


class BipedOptError(Exception):
    """Base class of every error raised by biped_opt."""


def _listing(options: Iterable[str], limit: int = 30) -> str:
    items = sorted(options)
    shown = ", ".join(items[:limit])
    if len(items) > limit:
        shown += f", ... ({len(items) - limit} more)"
    return shown


class RobotDescriptionError(BipedOptError):
    """A robot description (URDF, its extensions or the options given with it) is invalid."""


class RobotNotFoundError(RobotDescriptionError):
    """A robot name or path could not be resolved to a URDF file."""


class UnknownNameError(RobotDescriptionError):
    """A link, joint or frame name does not exist in the model.

    The message lists the names that do exist.
    """

    def __init__(self, kind: str, name: str, available: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.available = sorted(available)
        super().__init__(f"unknown {kind} {name!r}; available {kind}s: {_listing(self.available)}")

    def in_context(self, context: str) -> UnknownNameError:
        """This error with ``context`` (where the name was read) put before its message."""
        self.args = (f"{context}: {self.args[0]}",)
        return self


class InvalidNumberError(RobotDescriptionError):
    """A number of a robot description is not a finite decimal number."""


class InertialError(RobotDescriptionError):
    """A link's mass or inertia is physically impossible (negative, indefinite, ...)."""


class ActuationError(RobotDescriptionError):
    """The robot has no actuated joint, or an actuator's data are invalid."""


class FootError(RobotDescriptionError):
    """The feet of a robot are ill-defined (the same frame twice, ...)."""


class SymmetryError(RobotDescriptionError):
    """The left/right symmetry map does not pair the joints of the model."""


class MirrorError(SymmetryError):
    """Paired joints do not mirror each other (limits, kinematics or inertia differ)."""


class BackendError(BipedOptError):
    """A symbolic dynamics backend is unavailable or does not support the model."""


class ProblemDefinitionError(BipedOptError):
    """An optimal control problem is ill-formed (sizes, bounds, phases, transitions)."""


class SolverError(BipedOptError):
    """The NLP solver could not be run at all (not: did not converge; that is a status)."""


class ResultFileError(BipedOptError):
    """A saved result is missing, incomplete or of an unknown format."""


class DamagedResultError(ResultFileError):
    """A result file exists but is truncated, malformed or inconsistent with its partner."""


class OutputLocationError(BipedOptError):
    """An output location cannot receive the files a command would write there."""
