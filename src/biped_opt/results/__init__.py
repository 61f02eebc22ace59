"""A solved gait as a typed record, and its files.

:class:`GaitResult` (``gait_result``) holds the solution and its typed views:
:class:`GaitMetrics` and :class:`ActiveBounds` (``metrics``), :class:`Verification`
(``verification``).  ``files`` writes and reads ``result.json`` / ``result.npz`` as one unit,
``checks`` validates what was read, ``fields`` parses typed values, ``robot`` records the robot of
a result and loads it back.
"""

from biped_opt.results.gait_result import GaitResult
from biped_opt.results.metrics import ActiveBounds, GaitMetrics
from biped_opt.results.verification import Verification

__all__ = ["ActiveBounds", "GaitMetrics", "GaitResult", "Verification"]
