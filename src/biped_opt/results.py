"""Solved gaits as self-describing results: metrics, trajectories, save / load.

A :class:`GaitResult` is written to a folder as ``result.json`` (metadata and metrics, readable
by any tool) and ``result.npz`` (the full NLP solution, from which every trajectory is sampled
again after loading, and a uniform sampling of q for viewers that do not want to interpolate).
Viewers and plots read results only; nothing here builds an NLP.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from biped_opt.errors import ResultFileError
from biped_opt.ocp import Solution
from biped_opt.result_checks import FORMAT, REQUIRED_KEYS
from biped_opt.result_io import read_result_files, result_folder, write_result_files

__all__ = ["FORMAT", "REQUIRED_KEYS", "GaitResult"]


@dataclass
class GaitResult:
    """A solved (or failed) half-cycle gait.

    Attributes:
        meta: JSON-able metadata; at least :data:`REQUIRED_KEYS`, plus the robot source, the
            phase sequence (name, start [s], end [s], feet in contact), state layout, stiffness
            per joint [N m/rad] (None when rigid), K_zz statistics [N/m] and the verification.
        solution: the NLP solution (polynomial trajectories of every phase).
    """

    meta: dict[str, Any]
    solution: Solution
    extra: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------------ queries
    @property
    def status(self) -> str:
        """``"optimal"``, ``"acceptable"``, ``"infeasible"``, ``"max_iter"``, ..."""
        return str(self.meta["status"])

    @property
    def success(self) -> bool:
        """True when IPOPT converged (optimal or acceptable)."""
        return self.status in ("optimal", "acceptable")

    @property
    def cot(self) -> float:
        """Cost of Transport of eq. (7) over the half cycle [-] (NaN when not finite)."""
        value = self.meta["cot"]
        return float("nan") if value is None else float(value)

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
        nq, nv, na = self.meta["nq"], self.meta["nv"], self.meta["na"]
        out = {"q": x[:, :nq]}
        if self.meta["actuation"] == "soft":
            out["theta"] = x[:, nq : nq + na]
            out["v"] = x[:, nq + na : nq + na + nv]
            out["dtheta"] = x[:, nq + na + nv :]
        else:
            out["v"] = x[:, nq : nq + nv]
        return out

    def configurations(self, fps: float = 100.0) -> tuple[np.ndarray, np.ndarray]:
        """Uniformly sampled (times [s], q (n, nq)) of the half cycle, for viewers."""
        n = max(int(math.ceil(self.half_period * fps)) + 1, 2)
        t = np.linspace(0.0, self.half_period, n)
        return t, self.sample(t)["q"]

    # ------------------------------------------------------------------ persistence
    def save(self, folder: str | Path) -> Path:
        """Write ``result.json`` and ``result.npz`` into ``folder`` as one unit.

        See :mod:`biped_opt.result_io`: the folder is checked first, both files carry one
        ``result_id`` and a user URDF named by ``meta["robot_record"]`` is copied beside them.
        """
        arrays, sol_meta = self.solution.to_dict()
        t, q = self.configurations()
        arrays = {f"solution.{k}": v for k, v in arrays.items()}
        arrays["samples.t"] = t
        arrays["samples.q"] = q
        meta = dict(self.meta, format=FORMAT, solution=sol_meta)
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
