"""Typed records of a solved gait's figures: its metrics and its active bounds.

:class:`GaitMetrics` holds every figure ``result.json`` keeps about a solve (energy, stride,
stiffness, solver effort); :class:`ActiveBounds` the bounds the solution sits on.  Both parse
the flat metadata dict of a result (:meth:`GaitMetrics.from_meta`) and write it back
(:meth:`GaitMetrics.to_dict`), so a result file and its typed view carry the same numbers.  The
verification record is :class:`biped_opt.results.verification.Verification`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from biped_opt.results.fields import (
    float_list,
    float_map,
    mapping,
    opt_float,
    opt_int,
    opt_str,
)

__all__ = ["EFFORT_COT_UNIT", "ActiveBounds", "GaitMetrics", "KzzSummary"]

EFFORT_COT_UNIT = "N m s"
"""Unit of the paper's eq. (7) objective ``int ||u||^2 dt / (m g L)``."""


@dataclass(frozen=True)
class KzzSummary:
    """The stance leg's vertical stiffness K_zz over the half cycle, eq. (15) [N/m]."""

    mean: float | None
    """Mean over the samples [N/m]."""
    min: float | None
    """Smallest sample [N/m]."""
    max: float | None
    """Largest sample [N/m]."""
    t: tuple[float, ...] = ()
    """Sample times [s] of the half cycle."""
    values: tuple[float, ...] = ()
    """K_zz at those times [N/m]."""

    @classmethod
    def from_dict(cls, data: Any) -> KzzSummary:
        """Parse ``result.json["kzz"]`` (TypeError / ValueError when malformed)."""
        data = mapping(data, "kzz")
        return cls(
            mean=opt_float(data, "mean"),
            min=opt_float(data, "min"),
            max=opt_float(data, "max"),
            t=tuple(float_list(data.get("t", []), "kzz.t")),
            values=tuple(float_list(data.get("values", []), "kzz.values")),
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON-able record."""
        return {
            "mean": self.mean,
            "min": self.min,
            "max": self.max,
            "t": list(self.t),
            "values": list(self.values),
        }


def _opt_stiffness(meta: Mapping[str, Any]) -> dict[str, float] | None:
    value = meta.get("stiffness")
    return None if value is None else float_map(value, "stiffness")


@dataclass(frozen=True)
class GaitMetrics:
    """Every figure of a solve (None: not recorded, or not finite when it was written).

    The two costs of transport are different quantities (:mod:`biped_opt.gaits.metrics`):
    ``effort_cot`` is the paper's eq. (7) objective, ``mechanical_cot`` the dimensionless
    positive mechanical work per weight and distance.
    """

    effort_cot: float | None = None
    """``int ||u||^2 dt / (m g L)`` over the half cycle, eq. (7) [N m s] (squared torque per
    weight and distance; the paper's "Cost of Transport", also written as ``cot``)."""
    mechanical_cot: float | None = None
    """``W+ / (m g L)`` [-]: positive mechanical actuator work per weight and distance."""
    positive_work: float | None = None
    """``W+ = sum_i int max(u_i omega_i, 0) dt`` over the half cycle [J]."""
    absolute_work: float | None = None
    """``sum_i int |u_i omega_i| dt`` over the half cycle [J]."""
    mass: float | None = None
    """Robot mass m [kg]."""
    step_length: float | None = None
    """Step length L [m] (the distance of the half cycle)."""
    half_period: float | None = None
    """Half-cycle duration T_h [s]."""
    leg_length: float | None = None
    """Leg length l [m]."""
    switch_time: float | None = None
    """Phase switching time t_s [s] (duration of the first phase)."""
    switch_time_gradient: float | None = None
    """dJ*/dt_s at the final switching time [N m s / s] (None when t_s was not optimised)."""
    stiffness: dict[str, float] | None = None
    """Optimised spring stiffness per actuated joint [N m/rad] (None for rigid actuation)."""
    kzz: KzzSummary | None = None
    """Stance-leg vertical stiffness, eq. (15) [N/m] (None for rigid actuation)."""
    iterations: int | None = None
    """IPOPT iterations, summed over every stage of the solve."""
    solve_time_s: float | None = None
    """IPOPT time, summed over the stages [s]."""
    build_time_s: float | None = None
    """Time to build the NLP [s]."""
    wall_time_s: float | None = None
    """Wall time of the whole solve (build, homotopy, stages) [s]."""
    function_evaluation_fraction: float | None = None
    """Share of the IPOPT time spent in CasADi function evaluations [-]."""
    max_constraint_violation: float | None = None
    """Largest constraint violation of the solution [units of the constraint rows]."""
    worst_constraint: str | None = None
    """Name of the constraint row with that violation."""

    @property
    def cot(self) -> float | None:
        """Alias of :attr:`effort_cot` (eq. (7) [N m s]), the name ``result.json`` also uses."""
        return self.effort_cot

    @classmethod
    def from_meta(cls, meta: Mapping[str, Any]) -> GaitMetrics:
        """Parse the metrics of a result's metadata (missing keys: None; ``effort_cot``
        falls back to ``cot``; TypeError / ValueError when a value is malformed)."""
        effort = "effort_cot" if meta.get("effort_cot") is not None else "cot"
        kzz = meta.get("kzz")
        return cls(
            effort_cot=opt_float(meta, effort),
            mechanical_cot=opt_float(meta, "mechanical_cot"),
            positive_work=opt_float(meta, "positive_work"),
            absolute_work=opt_float(meta, "absolute_work"),
            mass=opt_float(meta, "mass"),
            step_length=opt_float(meta, "step_length"),
            half_period=opt_float(meta, "half_period"),
            leg_length=opt_float(meta, "leg_length"),
            switch_time=opt_float(meta, "switch_time"),
            switch_time_gradient=opt_float(meta, "switch_time_gradient"),
            stiffness=_opt_stiffness(meta),
            kzz=None if kzz is None else KzzSummary.from_dict(kzz),
            iterations=opt_int(meta, "iterations"),
            solve_time_s=opt_float(meta, "solve_time_s"),
            build_time_s=opt_float(meta, "build_time_s"),
            wall_time_s=opt_float(meta, "wall_time_s"),
            function_evaluation_fraction=opt_float(meta, "function_evaluation_fraction"),
            max_constraint_violation=opt_float(meta, "max_constraint_violation"),
            worst_constraint=opt_str(meta, "worst_constraint"),
        )

    def to_dict(self) -> dict[str, Any]:
        """The metadata keys of these metrics (every field, null when None), plus ``cot``
        (alias of ``effort_cot``) and ``effort_cot_unit``."""
        out: dict[str, Any] = {"cot": self.effort_cot}
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if isinstance(value, KzzSummary):
                value = value.to_dict()
            elif isinstance(value, dict):
                value = dict(value)
            out[name] = value
            if name == "effort_cot":
                out["effort_cot_unit"] = EFFORT_COT_UNIT
        return out


def _records(value: Any, what: str) -> list[dict[str, Any]]:
    if not isinstance(value, list):
        raise TypeError(f"{what} is {value!r}; valid: a list of bound records")
    return [dict(mapping(v, what)) for v in value]


def _named_records(value: Any, what: str) -> dict[str, dict[str, Any]]:
    return {str(k): dict(mapping(v, f"{what}.{k}")) for k, v in mapping(value, what).items()}


@dataclass(frozen=True)
class ActiveBounds:
    """The bounds a solution sits on (:func:`biped_opt.gaits.bounds.active_bounds`).

    Each record holds the value, its bounds, ``active`` (``"lower"``, ``"upper"`` or None) and
    the multiplier; node bounds also the phase, the variable (``"v[knee]"``, ``"u[hip]"``) and
    the number of nodes.
    """

    durations: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per phase name: its duration bound record [s]."""
    stiffness: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per stiffness parameter label: its bound record [N m/rad]."""
    states: list[dict[str, Any]] = field(default_factory=list)
    """Active state bounds (positions [m | rad], velocities [m/s | rad/s])."""
    torques: list[dict[str, Any]] = field(default_factory=list)
    """Active torque bounds [N m]."""

    @classmethod
    def from_dict(cls, data: Any) -> ActiveBounds:
        """Parse ``result.json["active_bounds"]`` (None or absent parts: empty)."""
        data = mapping(data or {}, "active_bounds")
        return cls(
            durations=_named_records(data.get("durations") or {}, "active_bounds.durations"),
            stiffness=_named_records(data.get("stiffness") or {}, "active_bounds.stiffness"),
            states=_records(data.get("states") or [], "active_bounds.states"),
            torques=_records(data.get("torques") or [], "active_bounds.torques"),
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON-able record."""
        return {
            "states": [dict(r) for r in self.states],
            "torques": [dict(r) for r in self.torques],
            "durations": {k: dict(v) for k, v in self.durations.items()},
            "stiffness": {k: dict(v) for k, v in self.stiffness.items()},
        }

    def active_stiffness(self) -> dict[str, str]:
        """Stiffness parameters on a bound: label -> ``"lower"`` / ``"upper"``."""
        return {k: v["active"] for k, v in self.stiffness.items() if v.get("active")}
