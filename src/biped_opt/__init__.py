"""biped_opt: optimal gait synthesis for legged robots with rigid or series-elastic actuation."""

import os as _os

# One BLAS / OpenMP thread unless the user chose otherwise (set before casadi loads its bundled
# OpenBLAS and libgomp).  Measured on the rigid walk (24, 8), 2 cores: with the default threads
# IPOPT's first stage used 4.2 s of CPU for 3.5 s wall, 2.7 s of it system time spent by idle
# threads spinning; with one thread 3.2 s CPU for 3.3 s wall, which leaves the second core to a
# second sweep worker.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

from biped_opt.errors import BipedOptError  # noqa: E402
from biped_opt.model import (  # noqa: E402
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
