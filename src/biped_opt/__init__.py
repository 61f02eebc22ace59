"""biped_opt: optimal gait synthesis for legged robots with rigid or series-elastic actuation."""

from biped_opt.errors import BipedOptError
from biped_opt.model import (
    ActuatorSpec,
    Foot,
    FootSpec,
    LoopClosure,
    Robot,
    Symmetry,
    load_robot,
)

__version__ = "0.1.0"

__all__ = [
    "ActuatorSpec",
    "BipedOptError",
    "Foot",
    "FootSpec",
    "LoopClosure",
    "Robot",
    "Symmetry",
    "__version__",
    "load_robot",
]
