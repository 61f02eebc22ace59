"""One interface, two backends, for the symbolic multibody functions of a ``pinocchio.Model``.

``Multibody(model, backend=...)`` builds named, cached ``casadi.Function`` objects:

==========================  =============================  ===============================
attribute / method          Function                       meaning
==========================  =============================  ===============================
``mb.rnea``                 ``rnea(q, v, a) -> tau``       inverse dynamics [N m | N]
``mb.crba``                 ``mass_matrix(q) -> M``        joint-space inertia (nv x nv)
``mb.aba``                  ``forward_dynamics(q, v, tau)  forward dynamics [rad/s^2 | m/s^2]
                            -> a``
``mb.nle``                  ``nonlinear_effects(q, v)      rnea(q, v, 0) = C v + g
                            -> h``
``mb.frame_position(f)``    ``<f>_position(q) -> p``       [m], world
``mb.frame_rotation(f)``    ``<f>_rotation(q) -> R``       3 x 3, frame axes in world
``mb.frame_jacobian(f)``    ``<f>_jacobian(q) -> J``       6 x nv, LOCAL_WORLD_ALIGNED
``mb.frame_drift(f)``       ``<f>_drift(q, v) -> Jdot v``  6, classical accel. at a = 0, LWA
``mb.com``                  ``com(q) -> c``                centre of mass [m], world
==========================  =============================  ===============================

Backends: ``"pinocchio"`` uses ``pinocchio.casadi`` (a compiled add-on, not in PyPI's ``pin``;
``scripts/build_pinocchio_casadi.sh`` builds it); ``"builtin"`` uses the CasADi SX port of the
algorithms in :mod:`biped_opt.dynamics.builtin`.  ``"auto"`` takes ``pinocchio`` when
``pinocchio.casadi`` imports and ``builtin`` otherwise; the environment variable
``BIPED_OPT_BACKEND`` (``pinocchio`` | ``builtin`` | ``auto``) overrides ``"auto"``.
Both backends produce Functions with the same names, inputs and outputs; the model's
``armature`` is included by both (rnea adds ``armature * a``, crba adds it to the diagonal).
"""

from __future__ import annotations

import os
import warnings
from typing import Any

import casadi as ca

from biped_opt.dynamics.builtin import BuiltinAlgorithms
from biped_opt.errors import BackendError, UnknownNameError

BACKENDS = ("auto", "pinocchio", "builtin")
ENV_BACKEND = "BIPED_OPT_BACKEND"


def pinocchio_casadi_available() -> tuple[bool, str]:
    """Whether ``pinocchio.casadi`` imports here, and the reason when it does not."""
    try:
        _import_cpin()
    except BackendError as exc:
        return False, str(exc)
    return True, ""


def _import_cpin() -> Any:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            import pinocchio.casadi as cpin  # noqa: PLC0415
    except ImportError as exc:
        raise BackendError(
            "the 'pinocchio' backend needs pinocchio.casadi, which is not importable here "
            f"({exc}); PyPI's pin wheels do not include it: install the add-on wheel or build it "
            "with scripts/build_pinocchio_casadi.sh, or use backend='builtin'"
        ) from exc
    return cpin


def resolve_backend(backend: str) -> str:
    """Map ``"auto"`` (and the ``BIPED_OPT_BACKEND`` override) to a concrete backend name."""
    if backend not in BACKENDS:
        raise BackendError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if backend == "auto":
        env = os.environ.get(ENV_BACKEND, "auto").strip().lower() or "auto"
        if env not in BACKENDS:
            raise BackendError(
                f"environment variable {ENV_BACKEND}={env!r} is not a backend; "
                f"valid: {', '.join(BACKENDS)}"
            )
        if env != "auto":
            return env
        ok, _ = pinocchio_casadi_available()
        return "pinocchio" if ok else "builtin"
    return backend


class _PinocchioAlgorithms:
    """The same operations as :class:`BuiltinAlgorithms`, evaluated through pinocchio.casadi."""

    def __init__(self, model) -> None:
        self.cpin = _import_cpin()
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


class Multibody:
    """Symbolic multibody functions of ``model`` (a ``pinocchio.Model``); see the module docs.

    Args:
        model: the Pinocchio model (numeric, ``double`` scalar).
        backend: ``"auto"`` | ``"pinocchio"`` | ``"builtin"``.

    Raises:
        BackendError: unknown backend, ``pinocchio.casadi`` missing for ``"pinocchio"``, or a
            joint type the builtin backend does not support.
    """

    def __init__(self, model, backend: str = "auto") -> None:
        self.model = model
        self.backend = resolve_backend(backend)
        if self.backend == "pinocchio":
            self._alg: Any = _PinocchioAlgorithms(model)
        else:
            self._alg = BuiltinAlgorithms(model)
        self.nq = int(model.nq)
        self.nv = int(model.nv)
        self._cache: dict[tuple, ca.Function] = {}
        self._q = ca.SX.sym("q", self.nq)
        self._v = ca.SX.sym("v", self.nv)
        self._a = ca.SX.sym("a", self.nv)
        self._tau = ca.SX.sym("tau", self.nv)

    def __repr__(self) -> str:
        return f"Multibody(nq={self.nq}, nv={self.nv}, backend={self.backend!r})"

    # ---- helpers -----------------------------------------------------------------------------

    def frame_id(self, name: str) -> int:
        """Index of the frame ``name`` in ``model.frames`` (UnknownNameError lists the names).

        When several frames share the name (URDF: a joint and a link of the same name), the
        first of type OP_FRAME, BODY, FIXED_JOINT, JOINT, SENSOR is taken.
        """
        matches = [i for i, f in enumerate(self.model.frames) if f.name == name]
        if not matches:
            raise UnknownNameError("frame", name, {f.name for f in self.model.frames})
        if len(matches) == 1:
            return matches[0]
        import pinocchio as pin  # noqa: PLC0415

        order = [
            pin.FrameType.OP_FRAME,
            pin.FrameType.BODY,
            pin.FrameType.FIXED_JOINT,
            pin.FrameType.JOINT,
            pin.FrameType.SENSOR,
        ]
        return min(matches, key=lambda i: order.index(self.model.frames[i].type))

    def _cached(self, key: tuple, build) -> ca.Function:
        fn = self._cache.get(key)
        if fn is None:
            fn = build()
            self._cache[key] = fn
        return fn

    # ---- dynamics ----------------------------------------------------------------------------

    @property
    def rnea(self) -> ca.Function:
        """``rnea(q, v, a) -> tau``: M(q) a + C(q, v) v + g(q) [N m | N]."""
        q, v, a = self._q, self._v, self._a
        return self._cached(
            ("rnea",),
            lambda: ca.Function(
                "rnea", [q, v, a], [self._alg.rnea(q, v, a)], ["q", "v", "a"], ["tau"]
            ),
        )

    @property
    def nle(self) -> ca.Function:
        """``nonlinear_effects(q, v) -> h`` = rnea(q, v, 0) [N m | N]."""
        q, v = self._q, self._v
        return self._cached(
            ("nle",),
            lambda: ca.Function(
                "nonlinear_effects",
                [q, v],
                [self._alg.rnea(q, v, ca.SX.zeros(self.nv, 1))],
                ["q", "v"],
                ["h"],
            ),
        )

    @property
    def crba(self) -> ca.Function:
        """``mass_matrix(q) -> M`` (nv x nv, symmetric) [kg m^2 | kg]."""
        q = self._q
        return self._cached(
            ("crba",),
            lambda: ca.Function("mass_matrix", [q], [self._alg.crba(q)], ["q"], ["M"]),
        )

    @property
    def aba(self) -> ca.Function:
        """``forward_dynamics(q, v, tau) -> a`` [rad/s^2 | m/s^2]."""
        q, v, tau = self._q, self._v, self._tau
        return self._cached(
            ("aba",),
            lambda: ca.Function(
                "forward_dynamics",
                [q, v, tau],
                [self._alg.aba(q, v, tau)],
                ["q", "v", "tau"],
                ["a"],
            ),
        )

    # ---- frames ------------------------------------------------------------------------------

    def _placement_fn(self, name: str) -> ca.Function:
        fid = self.frame_id(name)
        q = self._q

        def build() -> ca.Function:
            R, p = self._alg.frame_placement(q, fid)
            return ca.Function(f"{name}_placement", [q], [R, p], ["q"], ["R", "p"])

        return self._cached(("placement", name), build)

    def frame_position(self, name: str) -> ca.Function:
        """``<name>_position(q) -> p`` (3,) [m]: origin of the frame in the world."""
        q = self._q

        def build() -> ca.Function:
            _, p = self._placement_fn(name)(q)
            return ca.Function(f"{name}_position", [q], [p], ["q"], ["p"])

        return self._cached(("position", name), build)

    def frame_rotation(self, name: str) -> ca.Function:
        """``<name>_rotation(q) -> R`` (3 x 3): the frame's axes expressed in the world."""
        q = self._q

        def build() -> ca.Function:
            R, _ = self._placement_fn(name)(q)
            return ca.Function(f"{name}_rotation", [q], [R], ["q"], ["R"])

        return self._cached(("rotation", name), build)

    def frame_jacobian(self, name: str) -> ca.Function:
        """``<name>_jacobian(q) -> J`` (6 x nv), LOCAL_WORLD_ALIGNED (linear; angular)."""
        fid = self.frame_id(name)
        q = self._q
        return self._cached(
            ("jacobian", name),
            lambda: ca.Function(
                f"{name}_jacobian", [q], [self._alg.frame_jacobian(q, fid)], ["q"], ["J"]
            ),
        )

    def frame_drift(self, name: str) -> ca.Function:
        """``<name>_drift(q, v) -> Jdot v`` (6,): classical acceleration of the frame origin and
        angular acceleration at a = 0, LOCAL_WORLD_ALIGNED [m/s^2, rad/s^2]."""
        fid = self.frame_id(name)
        q, v = self._q, self._v
        return self._cached(
            ("drift", name),
            lambda: ca.Function(
                f"{name}_drift",
                [q, v],
                [self._alg.frame_drift(q, v, fid)],
                ["q", "v"],
                ["Jdot_v"],
            ),
        )

    @property
    def com(self) -> ca.Function:
        """``com(q) -> c`` (3,) [m]: centre of mass of the whole model in the world."""
        q = self._q
        return self._cached(
            ("com",),
            lambda: ca.Function("com", [q], [self._alg.center_of_mass(q)], ["q"], ["c"]),
        )
