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

Backends (:class:`~biped_opt.vocabulary.Backend`): ``PINOCCHIO`` uses ``pinocchio.casadi``
(:mod:`biped_opt.dynamics.pinocchio_backend`; a compiled add-on, not in PyPI's ``pin``);
``BUILTIN`` uses the CasADi SX port of the algorithms in :mod:`biped_opt.dynamics.builtin`.
``AUTO`` is resolved by :func:`~biped_opt.dynamics.backend_choice.resolve_backend`.
Both backends produce Functions with the same names, inputs and outputs; the model's
``armature`` is included by both (rnea adds ``armature * a``, crba adds it to the diagonal).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import pinocchio as pin

from biped_opt.dynamics.backend_choice import (
    BACKENDS,
    ENV_BACKEND,
    parse_backend,
    resolve_backend,
)
from biped_opt.dynamics.builtin import BuiltinAlgorithms
from biped_opt.dynamics.pinocchio_backend import PinocchioAlgorithms, pinocchio_casadi_available
from biped_opt.errors import UnknownNameError
from biped_opt.vocabulary import Backend

__all__ = [
    "BACKENDS",
    "ENV_BACKEND",
    "Multibody",
    "parse_backend",
    "pinocchio_casadi_available",
    "resolve_backend",
]

_FRAME_TYPE_ORDER = (
    pin.FrameType.OP_FRAME,
    pin.FrameType.BODY,
    pin.FrameType.FIXED_JOINT,
    pin.FrameType.JOINT,
    pin.FrameType.SENSOR,
)


class Multibody:
    """Symbolic multibody functions of ``model`` (a ``pinocchio.Model``); see the module docs.

    Args:
        model: the Pinocchio model (numeric, ``double`` scalar).
        backend: a :class:`~biped_opt.vocabulary.Backend` or its name (``"auto"``,
            ``"pinocchio"``, ``"builtin"``).  ``AUTO`` is resolved here, once: to the value of
            the environment variable ``BIPED_OPT_BACKEND`` when it names a concrete backend,
            else to ``PINOCCHIO`` when ``pinocchio.casadi`` imports and ``BUILTIN`` otherwise.
            The resolved backend is :attr:`backend`.

    Raises:
        BackendError: unknown backend, ``pinocchio.casadi`` missing for ``"pinocchio"``, or a
            joint type the builtin backend does not support.
    """

    def __init__(self, model: pin.Model, backend: Backend | str = Backend.AUTO) -> None:
        self.model = model
        self.backend: Backend = resolve_backend(backend)
        if self.backend is Backend.PINOCCHIO:
            self._alg: Any = PinocchioAlgorithms(model)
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
        return f"Multibody(nq={self.nq}, nv={self.nv}, backend={self.backend.value!r})"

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
        return min(matches, key=lambda i: _FRAME_TYPE_ORDER.index(self.model.frames[i].type))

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
