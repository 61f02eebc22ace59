"""Solved gaits as self-describing results: metrics, trajectories, save / load.

A :class:`GaitResult` is written to a folder as ``result.json`` (metadata and metrics, readable
by any tool) and ``result.npz`` (the full NLP solution, from which every trajectory is sampled
again after loading, and a uniform sampling of q for viewers that do not want to interpolate).
Viewers and plots read results only; nothing here builds an NLP.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from biped_opt.errors import ResultFileError
from biped_opt.ocp import Solution

FORMAT = "biped_opt.gait/1"
REQUIRED_KEYS = (
    "status",
    "cot",
    "stiffness",
    "gait",
    "actuation",
    "speed",
    "clearance",
    "step_length",
    "half_period",
    "switch_time",
    "iterations",
    "solve_time_s",
    "max_constraint_violation",
)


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
        """Cost of Transport of eq. (7) over the half cycle [-]."""
        return float(self.meta["cot"])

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
        """Write ``result.json`` and ``result.npz`` into ``folder`` (atomically each)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        arrays, sol_meta = self.solution.to_dict()
        t, q = self.configurations()
        arrays = {f"solution.{k}": v for k, v in arrays.items()}
        arrays["samples.t"] = t
        arrays["samples.q"] = q
        meta = dict(self.meta, format=FORMAT, solution=sol_meta)
        _atomic_write(folder / "result.npz", lambda f: np.savez_compressed(f, **arrays))
        text = json.dumps(_jsonable(meta), indent=2, allow_nan=False)
        _atomic_write(folder / "result.json", lambda f: f.write(text.encode()))
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> GaitResult:
        """Read a result folder written by :meth:`save`."""
        folder = Path(folder)
        jpath, npath = folder / "result.json", folder / "result.npz"
        for p in (jpath, npath):
            if not p.is_file():
                raise ResultFileError(
                    f"{p} is missing; a result folder holds result.json and result.npz "
                    "(written by `biped-opt solve`)"
                )
        try:
            meta = json.loads(jpath.read_text())
        except json.JSONDecodeError as exc:
            raise ResultFileError(f"{jpath} is not valid JSON: {exc}") from None
        if meta.get("format") != FORMAT:
            raise ResultFileError(
                f"{jpath} has format {meta.get('format')!r}; this version reads {FORMAT!r}"
            )
        missing = [k for k in REQUIRED_KEYS if k not in meta]
        if missing:
            raise ResultFileError(f"{jpath} lacks the keys {missing}")
        with np.load(npath) as data:
            arrays = {
                k[len("solution.") :]: data[k] for k in data.files if k.startswith("solution.")
            }
        solution = Solution.from_dict(arrays, meta.pop("solution"))
        return cls(meta=meta, solution=solution)


def _atomic_write(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        value = float(obj)
        return value if math.isfinite(value) else None
    return obj
