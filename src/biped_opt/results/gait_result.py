"""Solved gaits as self-describing results: metrics, trajectories, save / load.

A :class:`GaitResult` is written to a folder as ``result.json`` (metadata and metrics, readable
by any tool) and ``result.npz`` (the full NLP solution, from which every trajectory is sampled
again after loading, and a uniform sampling of q for viewers that do not want to interpolate).
Viewers and plots read results only; nothing here builds an NLP.

The json is written from the result's typed fields (:class:`~biped_opt.results.metrics.
GaitMetrics`, :class:`~biped_opt.results.verification.Verification`, ...) and carries
``format_version`` (:data:`~biped_opt.results.checks.FORMAT_VERSION`); files without it, written
before it existed, are read as version 1.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from biped_opt.dynamics.state_layout import StateLayout
from biped_opt.errors import ResultFileError
from biped_opt.ocp import Solution
from biped_opt.results.checks import (
    FORMAT,
    FORMAT_VERSION,
    REQUIRED_KEYS,
    parse_typed_fields,
)
from biped_opt.results.files import read_result_files, result_folder, write_result_files
from biped_opt.results.metrics import ActiveBounds, GaitMetrics
from biped_opt.results.verification import Verification, weight_torque
from biped_opt.vocabulary import Actuation, Gait, Status

__all__ = ["FORMAT", "FORMAT_VERSION", "REQUIRED_KEYS", "GaitResult"]


@dataclass
class GaitResult:
    """A solved (or failed) half-cycle gait.

    ``meta`` is the flat JSON-able record that ``result.json`` holds; the typed fields
    (:attr:`status`, :attr:`metrics`, :attr:`verification`, :attr:`active_bounds` and the
    identity :attr:`gait`, :attr:`actuation`, :attr:`speed`, :attr:`clearance`,
    :attr:`robot_name`) are parsed from it on every access, so they always agree with it, also
    after ``meta`` was changed in place.  :meth:`save` writes ``result.json`` from the typed
    fields.

    Attributes:
        meta: JSON-able metadata; at least :data:`REQUIRED_KEYS`, plus the robot source, the
            phase sequence (name, start [s], end [s], feet in contact), state layout, stiffness
            per joint [N m/rad] (None when rigid), K_zz statistics [N/m] and the verification.
        solution: the NLP solution (polynomial trajectories of every phase).
        extra: facts about this object that are not saved (``folder``: where it was loaded from).
    """

    meta: dict[str, Any]
    solution: Solution
    extra: dict[str, Any] = field(default_factory=dict)

    def primal_only(self) -> GaitResult:
        """This result with the duals of its solution dropped: a start that gives IPOPT or
        fatrop its trajectories but no multipliers (:func:`~biped_opt.gaits.solve.solve`)."""
        solution = replace(self.solution, lam_x=None, lam_g=None)
        return GaitResult(dict(self.meta), solution, dict(self.extra))

    @classmethod
    def from_meta(
        cls,
        meta: dict[str, Any],
        solution: Solution,
        verification: Verification | None = None,
    ) -> GaitResult:
        """A result whose typed fields are checked now (a malformed value raises TypeError or
        ValueError naming the key), with ``verification`` recorded when given."""
        result = cls(meta=meta, solution=solution)
        if verification is not None:
            result.verification = verification
        parse_typed_fields(result.meta)
        return result

    # ------------------------------------------------------------------ identity
    @property
    def gait(self) -> Gait:
        """Walking or running."""
        return Gait.parse(self.meta["gait"])

    @property
    def actuation(self) -> Actuation:
        """Rigid or series-elastic (soft) actuation."""
        return Actuation.parse(self.meta["actuation"])

    @property
    def speed(self) -> float:
        """Average forward speed v [m/s]."""
        return float(self.meta["speed"])

    @property
    def clearance(self) -> float:
        """Swing-foot clearance f_h [m]."""
        return float(self.meta["clearance"])

    @property
    def robot_name(self) -> str | None:
        """Name of the robot the gait was solved for."""
        name = self.meta.get("robot")
        return None if name is None else str(name)

    # ------------------------------------------------------------------ outcome
    @property
    def status(self) -> Status:
        """How the solve ended (:class:`~biped_opt.vocabulary.Status`; compares equal to its
        string value, ``"optimal"``, ``"acceptable"``, ``"max_iter"``, ...)."""
        return Status.parse(self.meta["status"], "status")

    @property
    def converged(self) -> bool:
        """True when IPOPT converged (optimal or acceptable)."""
        return self.status.converged

    @property
    def success(self) -> bool:
        """Alias of :attr:`converged`."""
        return self.converged

    @property
    def metrics(self) -> GaitMetrics:
        """Every figure of the solve (:class:`~biped_opt.results.metrics.GaitMetrics`)."""
        return GaitMetrics.from_meta(self.meta)

    @property
    def active_bounds(self) -> ActiveBounds:
        """The bounds the solution sits on."""
        return ActiveBounds.from_dict(self.meta.get("active_bounds"))

    @property
    def verification(self) -> Verification | None:
        """The independent verification (None when it did not run)."""
        record = self.meta.get("verification")
        return None if record is None else Verification.from_dict(record)

    @verification.setter
    def verification(self, value: Verification | Mapping[str, Any] | None) -> None:
        if isinstance(value, Mapping):
            value = Verification.from_dict(value)
        self.meta["verification"] = None if value is None else value.to_dict()

    @property
    def verified(self) -> bool | None:
        """Whether every verification check passes (None when the verification did not run);
        see :meth:`~biped_opt.results.verification.Verification.checks`."""
        return verified_record(self.meta)

    @property
    def cot(self) -> float:
        """Cost of Transport of eq. (7) over the half cycle [N m s] (NaN when not finite)."""
        value = self.metrics.effort_cot
        return float("nan") if value is None else value

    @property
    def half_period(self) -> float:
        """T_h [s]."""
        return float(self.meta["half_period"])

    def phase_at(self, t: float) -> dict[str, Any]:
        """The phase record (name, start, end, contacts) containing absolute time t [s]."""
        phases = self.meta["phases"]
        for ph in phases:
            if t <= ph["end"] + 1e-12:
                return ph
        return phases[-1]

    def sample(self, t: float | np.ndarray) -> dict[str, np.ndarray]:
        """States, controls and algebraic variables at absolute times t [s] of the half cycle.

        Returns a dict with ``t`` (n,), ``x`` (n, nx), ``q`` (n, nq), ``v`` (n, nv), ``u`` (n, nu)
        and, for SEAs, ``theta`` and ``dtheta`` (n, na).  Algebraic variables (contact wrenches)
        have phase-dependent sizes and are returned per phase by :meth:`sample_phase`.
        """
        times = np.atleast_1d(np.asarray(t, dtype=float))
        T = self.half_period
        if np.any(times < -1e-9) or np.any(times > T + 1e-9):
            raise ResultFileError(f"times must lie in [0, {T:.6g}] s (the half cycle)")
        xs, us = [], []
        for ti in times:
            ph = self.phase_at(float(ti))
            local = min(max(float(ti) - ph["start"], 0.0), ph["end"] - ph["start"])
            s = self.solution.phase(ph["name"]).sample(local)
            xs.append(np.asarray(s.x).reshape(-1))
            us.append(np.asarray(s.u).reshape(-1))
        x = np.array(xs)
        return {"t": times, "x": x, "u": np.array(us), **self.split_state(x)}

    def sample_phase(self, name: str, t_local: float | np.ndarray):
        """The phase trajectory's own sample (x, u, z) at phase-local times [s]."""
        return self.solution.phase(name).sample(t_local)

    def split_state(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Split states (n, nx) into q, v (and theta, dtheta for SEAs)."""
        return self.state_layout.split(np.asarray(x))

    @property
    def state_layout(self) -> StateLayout:
        """Where q, v (and theta, dtheta for SEAs) sit in the states."""
        meta = self.meta
        elastic = self.actuation is Actuation.SOFT
        return StateLayout(int(meta["nq"]), int(meta["nv"]), int(meta["na"]), elastic)

    def configurations(self, fps: float = 100.0) -> tuple[np.ndarray, np.ndarray]:
        """Uniformly sampled (times [s], q (n, nq)) of the half cycle, for viewers."""
        n = max(int(math.ceil(self.half_period * fps)) + 1, 2)
        t = np.linspace(0.0, self.half_period, n)
        return t, self.sample(t)["q"]

    # ------------------------------------------------------------------ persistence
    def to_record(self) -> dict[str, Any]:
        """The metadata of ``result.json``: ``meta`` with the typed fields written back from
        their parsed values and ``format_version`` = :data:`FORMAT_VERSION`."""
        out = dict(self.meta)
        out["status"] = self.status.value
        out["gait"] = self.gait.value
        out["actuation"] = self.actuation.value
        out["speed"] = self.speed
        out["clearance"] = self.clearance
        out.update(self.metrics.to_dict())
        ver = self.verification
        if ver is not None or "verification" in out:
            out["verification"] = None if ver is None else ver.to_dict()
        if "active_bounds" in out:
            out["active_bounds"] = self.active_bounds.to_dict()
        out["format_version"] = FORMAT_VERSION
        return out

    def save(self, folder: str | Path) -> Path:
        """Write ``result.json`` and ``result.npz`` into ``folder`` as one unit.

        See :mod:`biped_opt.results.files`: the folder is checked first, both files carry one
        ``result_id`` and a user URDF named by ``meta["robot_record"]`` is copied beside them.
        """
        arrays, sol_meta = self.solution.to_dict()
        t, q = self.configurations()
        arrays = {f"solution.{k}": v for k, v in arrays.items()}
        arrays["samples.t"] = t
        arrays["samples.q"] = q
        meta = dict(self.to_record(), format=FORMAT, solution=sol_meta)
        meta.pop("result_id", None)
        record = meta.get("robot_record")
        urdf = None
        if isinstance(record, dict) and record.get("source") == "file" and record.get("urdf"):
            urdf = Path(record["urdf"])
        return write_result_files(folder, meta, arrays, urdf_copy=urdf)

    @classmethod
    def load(cls, folder: str | Path) -> GaitResult:
        """Read and validate a result folder written by :meth:`save` (or its result.json).

        Raises ResultFileError (DamagedResultError for a damaged or inconsistent file).
        """
        folder = result_folder(folder)
        meta, arrays = read_result_files(folder)
        sol_meta = _with_nan(meta.pop("solution"))
        solution = Solution.from_dict(
            {k[len("solution.") :]: v for k, v in arrays.items() if k.startswith("solution.")},
            sol_meta,
        )
        return cls(meta=meta, solution=solution, extra={"folder": folder})


def verified_record(meta: Mapping[str, Any]) -> bool | None:
    """Whether the verification recorded in a ``result.json`` record passes every check (None
    when the verification did not run): the rule of :attr:`GaitResult.verified`."""
    record = meta.get("verification")
    if record is None:
        return None
    m = GaitMetrics.from_meta(meta)
    return Verification.from_dict(record).passed(weight_torque(m.mass, m.leg_length))


def _with_nan(sol_meta: dict[str, Any]) -> dict[str, Any]:
    """JSON null back to NaN in the solution's numeric fields (non-finite values are null)."""
    out = dict(sol_meta)
    for key in ("cost", "max_constraint_violation"):
        if out.get(key) is None:
            out[key] = float("nan")
    out["timings"] = {k: (float("nan") if v is None else v) for k, v in out["timings"].items()}
    out["constraint_violations"] = {
        k: (float("nan") if v is None else v)
        for k, v in (out.get("constraint_violations") or {}).items()
    }
    out.setdefault("return_status", "unknown")
    out.setdefault("iterations", 0)
    return out
