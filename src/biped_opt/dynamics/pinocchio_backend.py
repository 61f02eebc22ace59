"""The ``pinocchio`` backend: the multibody operations evaluated through ``pinocchio.casadi``.

``pinocchio.casadi`` is a compiled add-on, not in PyPI's ``pin`` wheels
(``scripts/build_pinocchio_casadi.sh`` builds it); it is imported only when this backend is
used, so a missing add-on costs nothing until then.
"""

from __future__ import annotations

import warnings
from typing import Any

import casadi as ca

from biped_opt.errors import BackendError

__all__ = ["PinocchioAlgorithms", "import_cpin", "pinocchio_casadi_available"]


def pinocchio_casadi_available() -> tuple[bool, str]:
    """Whether ``pinocchio.casadi`` imports here, and the reason when it does not."""
    try:
        import_cpin()
    except BackendError as exc:
        return False, str(exc)
    return True, ""


def import_cpin() -> Any:
    """The ``pinocchio.casadi`` module (BackendError saying how to get it when it is missing)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            # imported here: an optional compiled add-on, needed only by this backend
            import pinocchio.casadi as cpin  # noqa: PLC0415
    except ImportError as exc:
        raise BackendError(
            "the 'pinocchio' backend needs pinocchio.casadi, which is not importable here "
            f"({exc}); PyPI's pin wheels do not include it: install the add-on wheel or build it "
            "with scripts/build_pinocchio_casadi.sh, or use backend='builtin'"
        ) from exc
    return cpin


class PinocchioAlgorithms:
    """The same operations as :class:`~biped_opt.dynamics.builtin.BuiltinAlgorithms`,
    evaluated through pinocchio.casadi."""

    def __init__(self, model) -> None:
        self.cpin = import_cpin()
        self.model = model
        self.cmodel = self.cpin.Model(model)
        self.nq = int(model.nq)
        self.nv = int(model.nv)

    def _data(self):
        return self.cmodel.createData()

    def rnea(self, q, v, a):
        return self.cpin.rnea(self.cmodel, self._data(), q, v, a)

    def crba(self, q):
        M = self.cpin.crba(self.cmodel, self._data(), q)
        # pinocchio fills the upper triangle only
        return ca.triu(M) + ca.triu(M, False).T

    def aba(self, q, v, tau):
        return self.cpin.aba(self.cmodel, self._data(), q, v, tau)

    def frame_placement(self, q, frame_id):
        d = self._data()
        self.cpin.framesForwardKinematics(self.cmodel, d, q)
        M = d.oMf[frame_id]
        return M.rotation, M.translation

    def frame_jacobian(self, q, frame_id):
        d = self._data()
        return self.cpin.computeFrameJacobian(
            self.cmodel, d, q, frame_id, self.cpin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )

    def frame_drift(self, q, v, frame_id):
        d = self._data()
        self.cpin.forwardKinematics(self.cmodel, d, q, v, ca.SX.zeros(self.nv, 1))
        acc = self.cpin.getFrameClassicalAcceleration(
            self.cmodel, d, frame_id, self.cpin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return ca.vertcat(acc.linear, acc.angular)

    def center_of_mass(self, q):
        return self.cpin.centerOfMass(self.cmodel, self._data(), q, False)
