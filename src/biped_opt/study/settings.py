"""The solve settings of a study and the robot they load (cached once per process)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.builder import GaitOptions
from biped_opt.model import Robot
from biped_opt.model.loader import load_robot
from biped_opt.model.loop_levers import check_lever_scale
from biped_opt.model.robot_spec import robot_arguments
from biped_opt.vocabulary import Backend, RefineOrder, RotorInertia

__all__ = ["SETTINGS_FILE", "StudySettings", "clear_robot_cache", "load_study_robot"]

#: The file of a study folder that keeps the settings of its first run.
SETTINGS_FILE = "settings.json"


@dataclass(frozen=True)
class StudySettings:
    """How every case of a study is solved (picklable, JSON-able).

    Attributes:
        robot: robot identifier of the cases (built-in name, URDF path or example-robot-data
            name); the grid is built with it.
        feet: ``--foot`` option strings (``"left=FRAME[,heel=H,toe=T]"``); empty: defaults.
        pairs: ``--pair`` option strings (``"JOINT_A:JOINT_B"``); empty: derived from names.
        sagittal: lock the joints that leave the x-z plane (None: loader default).
        srdf: SRDF with ``<rotor_params>`` (None: none); motor_inertia, motor_damping,
            torque_limit: ``--motor-inertia`` ... option strings (``"VALUE"``, ``"JOINT=VALUE"``).
        loop_lever_scale: factor on the output lever of every closed loop (SoftLegs: the ankle
            four-bar's transmission ratio; :mod:`biped_opt.model.loop_levers`), 1: the URDF's.
        intervals: collocation intervals of (first phase, second phase); None: the gait
            defaults (walk (24, 8), run (6, 30)).
        degree: collocation polynomial degree c.
        max_iter: IPOPT iteration limit of each solve.
        backend: symbolic multibody backend (:class:`~biped_opt.vocabulary.Backend`; a string
            value is parsed).
        verify: re-simulate each converged gait with numeric Pinocchio.
        rotor_inertia, velocity_limit, min_phase_fraction, foot_length_scale, resolution: the
            :class:`GaitOptions` modelling
            choices of the same names (``rotor_inertia``: a
            :class:`~biped_opt.vocabulary.RotorInertia` or its string value).
        refine: solve each case with :func:`biped_opt.gaits.refine.solve_resolved` (finer
            meshes until no stiffness sits on a mesh cap and the drift is <= 1e-3; needs
            ``verify``).
        mesh_check: with ``refine``, also refine until twice the intervals change the CoT by
            < 1 % and every stiffness by < 5 % (:class:`~biped_opt.gaits.refine.Refinement`).
        refine_order: which resolution the refinement raises first
            (:class:`~biped_opt.vocabulary.RefineOrder`: ``auto``, the default, doubles the
            intervals of a soft run and raises the degree of every other gait first; a
            settings file without it was written when every gait refined degree first, and
            :meth:`from_dict` reads it as ``degree``).
    """

    robot: str = "softlegs"
    feet: tuple[str, ...] = ()
    pairs: tuple[str, ...] = ()
    sagittal: bool | None = None
    srdf: str | None = None
    motor_inertia: tuple[str, ...] = ()
    motor_damping: tuple[str, ...] = ()
    torque_limit: tuple[str, ...] = ()
    loop_lever_scale: float = 1.0
    intervals: tuple[int, int] | None = None
    degree: int = 3
    max_iter: int = 1500
    backend: Backend = Backend.AUTO
    verify: bool = True
    rotor_inertia: RotorInertia = RotorInertia.LINK
    velocity_limit: float | None = None
    min_phase_fraction: float = 0.08
    foot_length_scale: float = 1.0
    resolution: float | None = GaitOptions.resolution
    refine: bool = True
    mesh_check: bool = False
    refine_order: RefineOrder = RefineOrder.AUTO

    def __post_init__(self) -> None:
        object.__setattr__(self, "feet", tuple(self.feet))
        object.__setattr__(self, "pairs", tuple(self.pairs))
        object.__setattr__(self, "backend", Backend.parse(self.backend, "backend"))
        object.__setattr__(
            self, "rotor_inertia", RotorInertia.parse(self.rotor_inertia, "rotor_inertia")
        )
        object.__setattr__(
            self, "refine_order", RefineOrder.parse(self.refine_order, "refine_order")
        )
        for name in _ACTUATOR_OPTIONS:
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if self.intervals is not None:
            iv = tuple(int(n) for n in self.intervals)
            if len(iv) != 2 or min(iv) < 1:
                raise ProblemDefinitionError(
                    f"intervals must be two positive integers (first, second phase), got "
                    f"{self.intervals!r}"
                )
            object.__setattr__(self, "intervals", iv)
        object.__setattr__(self, "loop_lever_scale", check_lever_scale(self.loop_lever_scale))
        if self.mesh_check and not (self.refine and self.verify):
            raise ProblemDefinitionError(
                "mesh_check refines further: it needs refine=True and verify=True"
            )
        if int(self.degree) < 1:
            raise ProblemDefinitionError(f"degree must be >= 1, got {self.degree!r}")
        if int(self.max_iter) < 0:
            raise ProblemDefinitionError(f"max_iter must be >= 0, got {self.max_iter!r}")

    def gait_options(self) -> GaitOptions:
        """The :class:`~biped_opt.gaits.builder.GaitOptions` of every case."""
        return GaitOptions(
            intervals=self.intervals,
            degree=self.degree,
            backend=self.backend,
            rotor_inertia=self.rotor_inertia,
            velocity_limit=self.velocity_limit,
            min_phase_fraction=self.min_phase_fraction,
            foot_length_scale=self.foot_length_scale,
            resolution=self.resolution,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (tuples become lists)."""
        return json.loads(json.dumps(asdict(self)))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> StudySettings:
        """Inverse of :meth:`to_dict`."""
        d = dict(data)
        # a folder written before the option refined every gait degree first
        d.setdefault("refine_order", RefineOrder.DEGREE.value)
        if d.get("intervals") is not None:
            d["intervals"] = tuple(d["intervals"])
        d["feet"] = tuple(d.get("feet") or ())
        d["pairs"] = tuple(d.get("pairs") or ())
        for name in _ACTUATOR_OPTIONS:
            d[name] = tuple(d.get(name) or ())
        return cls(**d)


_ACTUATOR_OPTIONS = ("motor_inertia", "motor_damping", "torque_limit")


# ----------------------------------------------------------------------------------------------
# The robot cache (one load per process and robot description)

_ROBOTS: dict[tuple, Any] = {}


def load_study_robot(robot: str, settings: StudySettings) -> Robot:
    """The robot ``robot`` loaded with the settings' feet/pairs/sagittal options, cached."""
    actuators = tuple(getattr(settings, name) for name in _ACTUATOR_OPTIONS)
    key = (robot, settings.feet, settings.pairs, settings.sagittal, settings.srdf, actuators)
    key += (settings.loop_lever_scale,)
    if key not in _ROBOTS:
        kwargs = robot_arguments(
            list(settings.feet),
            list(settings.pairs),
            settings.sagittal,
            settings.srdf,
            *(list(a) for a in actuators),
            settings.loop_lever_scale,
        )
        _ROBOTS[key] = load_robot(robot, **kwargs)
    return _ROBOTS[key]


def clear_robot_cache() -> None:
    """Forget the robots loaded by :func:`load_study_robot` in this process."""
    _ROBOTS.clear()
