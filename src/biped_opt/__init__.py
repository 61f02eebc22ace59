"""biped_opt: optimal gait synthesis for legged robots with rigid or series-elastic actuation."""

from biped_opt.errors import BipedOptError

__version__ = "0.1.0"

__all__ = ["BipedOptError", "__version__"]
