"""The verification of a solved gait as a typed record, and the one verdict on it.

:func:`biped_opt.gaits.verify.verify_gait` returns a JSON-able dict (stored as
``result.json["verification"]``); :class:`Verification` is the same record with typed fields
(:meth:`Verification.from_dict` / :meth:`Verification.to_dict` convert both ways without loss).
:meth:`Verification.checks` compares it with the limits of a verified gait
(:data:`DRIFT_LIMIT`, :data:`LOOP_GAP_LIMIT`, :data:`DEFECT_LIMIT`); a gait is verified when
every check that applies passes.

State errors are infinity norms of state differences in the states' own units ([m], [rad],
[m/s], [rad/s]; mixed, not scaled).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from biped_opt.model.planar import GRAVITY
from biped_opt.results.fields import (
    float_list,
    float_map,
    mapping,
    opt_bool,
    opt_float,
    opt_int,
    opt_str,
)

__all__ = [
    "DEFECT_LIMIT",
    "DRIFT_LIMIT",
    "LOOP_GAP_LIMIT",
    "Check",
    "PhaseVerification",
    "Verification",
    "weight_torque",
]

DRIFT_LIMIT = 1e-2
"""Largest local re-simulation drift of a verified gait (``resim_drift_local``: infinity norm
of the state error after re-simulating one collocation interval, in the states' own units [m],
[rad], [m/s], [rad/s])."""

LOOP_GAP_LIMIT = 1e-8
"""Largest loop-closure gap [m] (planar distance between the two frames of a loop closure, over
every interval-boundary and collocation state of every phase) of a gait whose linkages are
treated as closed."""

DEFECT_LIMIT = 0.1
"""Largest relative fine-grid defect of a verified gait: the dynamics rows of the DAE residual
between the collocation points (``fine_defect_blocks``' ``link_dynamics`` and
``motor_dynamics`` [N m]) divided by the weight torque ``m g l`` of the robot (l: leg length).
Between the collocation points the residual is interpolation error of order h^c, not zero: on
SoftLegs at 0.4 m/s, f_h 0.01 m it is 4e-5 (rigid walk) and 3e-2 (soft walk, whose spring
modes are at the edge of what the mesh resolves, drift 7e-3).  The limit flags dynamics that
are grossly wrong between the nodes (a torque error of a tenth of the weight torque); the
re-simulation drift is the finer check."""

_DYNAMICS_BLOCKS = ("link_dynamics", "motor_dynamics")


@dataclass(frozen=True)
class Check:
    """One verification figure against its limit."""

    name: str
    """``"drift"``, ``"loop gap"`` or ``"defect"``."""
    value: float
    """The figure (drift: mixed state units; loop gap [m]; defect [m g l])."""
    limit: float
    """Its limit, same unit."""
    unit: str
    """Unit suffix for messages (``""``, ``" m"``, ``" m g l"``)."""

    @property
    def ok(self) -> bool:
        """Whether the figure is within its limit."""
        return self.value <= self.limit

    def text(self) -> str:
        """``"drift 1.0e-04 <= 0.01"``."""
        return f"{self.name} {self.value:.1e} {'<=' if self.ok else '>'} {self.limit:g}{self.unit}"


@dataclass(frozen=True)
class PhaseVerification:
    """The verification figures of one phase (None: not measured in this phase)."""

    resim_drift_local: float | None = None
    """Largest state error after re-simulating one interval of the phase [mixed state units]."""
    resim_drift_local_per_interval: tuple[float, ...] | None = None
    """That error per interval [mixed state units]."""
    resim_constraint_halfcycle: float | None = None
    """Largest contact / loop constraint drift of the open-loop run in this phase
    (``|c(q) - c(q_0)|`` [m, rad] and ``|J v|`` [m/s, rad/s]); None when the run stopped
    before the phase."""
    fine_defect_max: float | None = None
    """Largest |DAE residual| between the collocation points [units of the residual rows]."""
    fine_defect_rms: float | None = None
    """RMS of that residual [units of the residual rows]."""
    fine_defect_blocks: dict[str, float] | None = None
    """Largest |residual| per row block (``kinematic``, ``link_dynamics`` [N m], ...)."""
    fine_defect_worst_row: int | None = None
    """Residual row of ``fine_defect_max``."""
    collocation_defect_max: float | None = None
    """Largest |DAE residual| at the collocation points (what the NLP drove to zero)."""
    fine_points: int | None = None
    """Number of points the fine residual was evaluated at."""
    loop_gap: float | None = None
    """Largest loop-closure gap [m] (0 without loops)."""
    loop_gap_rate: float | None = None
    """Largest loop-closure gap rate [m/s] (0 without loops)."""

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PhaseVerification:
        """Parse one ``verification["phases"][name]`` record (TypeError / ValueError if bad)."""
        data = mapping(data, "phase verification")
        per_interval = data.get("resim_drift_local_per_interval")
        blocks = data.get("fine_defect_blocks")
        return cls(
            resim_drift_local=opt_float(data, "resim_drift_local"),
            resim_drift_local_per_interval=None
            if per_interval is None
            else tuple(float_list(per_interval, "resim_drift_local_per_interval")),
            resim_constraint_halfcycle=opt_float(data, "resim_constraint_halfcycle"),
            fine_defect_max=opt_float(data, "fine_defect_max"),
            fine_defect_rms=opt_float(data, "fine_defect_rms"),
            fine_defect_blocks=None if blocks is None else float_map(blocks, "fine_defect_blocks"),
            fine_defect_worst_row=opt_int(data, "fine_defect_worst_row"),
            collocation_defect_max=opt_float(data, "collocation_defect_max"),
            fine_points=opt_int(data, "fine_points"),
            loop_gap=opt_float(data, "loop_gap"),
            loop_gap_rate=opt_float(data, "loop_gap_rate"),
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON-able record (the keys :func:`~biped_opt.gaits.verify.verify_gait` writes;
        figures that were not measured are left out)."""
        out: dict[str, Any] = {}
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, tuple):
                value = list(value)
            elif isinstance(value, dict):
                value = dict(value)
            out[name] = value
        return out

    def dynamics_defect(self) -> float | None:
        """Largest fine defect of the dynamics rows (``link_dynamics``, ``motor_dynamics``)
        [N m], None when not measured."""
        blocks = self.fine_defect_blocks or {}
        values = [blocks[name] for name in _DYNAMICS_BLOCKS if name in blocks]
        return max(values) if values else None


@dataclass(frozen=True)
class Verification:
    """The independent verification of a solved gait (:func:`~biped_opt.gaits.verify.
    verify_gait`; see that module for how each figure is measured).  None: not measured."""

    resim_drift_local: float | None = None
    """Largest state error after re-simulating each interval from its collocated start
    [mixed state units]; the figure judged against :data:`DRIFT_LIMIT`."""
    resim_local_worst_state: str | None = None
    """State component of that maximum (``"q[knee]"``, ``"v[hip]"``, ...)."""
    resim_local_worst_interval: dict[str, Any] | None = None
    """``{"phase": name, "interval": k}`` of that maximum."""
    resim_drift_halfcycle: float | None = None
    """Largest state error of the open-loop half-cycle simulation [mixed state units]
    (reported, not judged: gaits are open-loop unstable)."""
    resim_worst_state: str | None = None
    """State component of the half-cycle maximum."""
    resim_halfcycle_worst_time: float | None = None
    """Time of the half-cycle maximum [s]."""
    resim_halfcycle_completed: bool | None = None
    """Whether the open-loop simulation stayed finite to the end of the half cycle."""
    resim_halfcycle_time_reached: float | None = None
    """Last time the open-loop simulation reached [s]."""
    resim_constraint_halfcycle: float | None = None
    """Largest constraint drift of the open-loop run over the phases [m, rad, m/s, rad/s]."""
    impact_state_error: float | None = None
    """Numeric impact map (eq. (5)) of the collocated pre-impact state vs the solved
    post-impact state [mixed state units]."""
    impact_impulse_error: float | None = None
    """The same for the impulse [N s | N m s] (None when the solution has none)."""
    fine_defect_max: float | None = None
    """Largest |DAE residual| between the collocation points over the phases [mixed units]."""
    fine_defect_rms: float | None = None
    """RMS of that residual over all fine points [mixed units]."""
    collocation_defect_max: float | None = None
    """Largest |DAE residual| at the collocation points [mixed units]."""
    loop_gap: float | None = None
    """Largest loop-closure gap [m] (0 for a robot without loops)."""
    loop_gap_rate: float | None = None
    """Largest loop-closure gap rate [m/s]."""
    loops_closed: bool | None = None
    """``loop_gap <= LOOP_GAP_LIMIT``."""
    substeps: int | None = None
    """RK4 steps per collocation interval of the re-simulation."""
    fine_factor: int | None = None
    """Fine residual points per interval."""
    phases: dict[str, PhaseVerification] = field(default_factory=dict)
    """The figures per phase, by phase name."""

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Verification:
        """Parse a ``verify_gait`` record (missing keys: None; TypeError / ValueError if bad)."""
        data = mapping(data, "verification")
        worst = data.get("resim_local_worst_interval")
        phases = mapping(data.get("phases") or {}, "verification phases")
        return cls(
            resim_drift_local=opt_float(data, "resim_drift_local"),
            resim_local_worst_state=opt_str(data, "resim_local_worst_state"),
            resim_local_worst_interval=None
            if worst is None
            else dict(mapping(worst, "resim_local_worst_interval")),
            resim_drift_halfcycle=opt_float(data, "resim_drift_halfcycle"),
            resim_worst_state=opt_str(data, "resim_worst_state"),
            resim_halfcycle_worst_time=opt_float(data, "resim_halfcycle_worst_time"),
            resim_halfcycle_completed=opt_bool(data, "resim_halfcycle_completed"),
            resim_halfcycle_time_reached=opt_float(data, "resim_halfcycle_time_reached"),
            resim_constraint_halfcycle=opt_float(data, "resim_constraint_halfcycle"),
            impact_state_error=opt_float(data, "impact_state_error"),
            impact_impulse_error=opt_float(data, "impact_impulse_error"),
            fine_defect_max=opt_float(data, "fine_defect_max"),
            fine_defect_rms=opt_float(data, "fine_defect_rms"),
            collocation_defect_max=opt_float(data, "collocation_defect_max"),
            loop_gap=opt_float(data, "loop_gap"),
            loop_gap_rate=opt_float(data, "loop_gap_rate"),
            loops_closed=opt_bool(data, "loops_closed"),
            substeps=opt_int(data, "substeps"),
            fine_factor=opt_int(data, "fine_factor"),
            phases={str(k): PhaseVerification.from_dict(v) for k, v in phases.items()},
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON-able record, keys as :func:`~biped_opt.gaits.verify.verify_gait` writes
        them (``impact_impulse_error`` is kept when None; other unmeasured figures are left
        out)."""
        out: dict[str, Any] = {}
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if name == "phases":
                out[name] = {k: v.to_dict() for k, v in value.items()}
            elif value is not None or (
                name == "impact_impulse_error" and self.impact_state_error is not None
            ):
                out[name] = dict(value) if isinstance(value, dict) else value
        return out

    # ---------------------------------------------------------------------- the verdict
    def relative_defect(self, weight_torque: float) -> float | None:
        """The fine-grid dynamics defect over the phases divided by ``weight_torque`` = m g l
        [N m] (see :data:`DEFECT_LIMIT`); None when not measured or the scale is not positive."""
        values = [d for ph in self.phases.values() if (d := ph.dynamics_defect()) is not None]
        if not values or weight_torque <= 0.0:
            return None
        return max(values) / weight_torque

    def checks(self, weight_torque: float) -> tuple[Check, ...]:
        """The checks that apply: the local drift (always; an unmeasured drift fails), the
        loop gap (robots with loops: a positive gap) and the relative dynamics defect (when
        measured).  ``weight_torque`` = m g l [N m]."""
        drift = math.inf if self.resim_drift_local is None else self.resim_drift_local
        gap = self.loop_gap if self.loop_gap is not None and self.loop_gap > 0.0 else None
        out = [Check("drift", drift, DRIFT_LIMIT, "")]
        if gap is not None:
            out.append(Check("loop gap", gap, LOOP_GAP_LIMIT, " m"))
        rel = self.relative_defect(weight_torque)
        if rel is not None:
            out.append(Check("defect", rel, DEFECT_LIMIT, " m g l"))
        return tuple(out)

    def passed(self, weight_torque: float) -> bool:
        """Whether every check of :meth:`checks` passes (the gait is verified)."""
        return all(c.ok for c in self.checks(weight_torque))


def weight_torque(mass: float | None, leg_length: float | None) -> float:
    """m g l [N m] of a robot of ``mass`` [kg] and leg length [m] (0 when either is unknown)."""
    return float(mass or 0.0) * GRAVITY * float(leg_length or 0.0)
