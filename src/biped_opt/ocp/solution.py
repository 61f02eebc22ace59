"""Solution of a transcribed OCP: status, timings, raw vectors and sampleable trajectories.

A :class:`Solution` holds only numpy arrays and plain Python values (no casadi object), so it
can be saved to / loaded from a ``.npz`` file (:meth:`Solution.save`, :meth:`Solution.load`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from biped_opt.errors import ProblemDefinitionError, ResultFileError
from biped_opt.ocp.collocation import lagrange_matrix
from biped_opt.vocabulary import Status

__all__ = ["PhaseTrajectory", "Sample", "Solution", "Status", "TimeOutOfRangeError", "Timings"]

_FORMAT = "biped_opt.ocp.Solution/1"


class TimeOutOfRangeError(ProblemDefinitionError):
    """A trajectory was sampled outside the time span of its phase."""


@dataclass(frozen=True)
class Timings:
    """Wall times [s]: the whole solve and the casadi function evaluations inside it."""

    t_wall_total: float = float("nan")
    nlp_f: float = 0.0
    nlp_g: float = 0.0
    nlp_grad_f: float = 0.0
    nlp_jac_g: float = 0.0
    nlp_hess_l: float = 0.0
    solver_setup: float = 0.0  #: time to create the nlpsol instance (0 when cached)

    @property
    def function_evaluations(self) -> float:
        """Sum of the function-evaluation wall times [s]."""
        return self.nlp_f + self.nlp_g + self.nlp_grad_f + self.nlp_jac_g + self.nlp_hess_l

    @property
    def function_evaluation_fraction(self) -> float:
        """Share of the solve wall time spent evaluating casadi functions."""
        if not np.isfinite(self.t_wall_total) or self.t_wall_total <= 0:
            return float("nan")
        return self.function_evaluations / self.t_wall_total


@dataclass(frozen=True)
class Sample:
    """Trajectories sampled at times ``t`` [s] (phase-local): rows = times."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    z: np.ndarray


@dataclass
class PhaseTrajectory:
    """Collocation solution of one phase.

    Attributes:
        name: phase name.
        t0: absolute start time of the phase [s] (sum of the previous durations).
        duration: [s].
        degree, scheme, tau: collocation degree, scheme name and points in [0, 1].
        x: boundary states (N + 1, nx); xc: collocation states (N, c, nx);
        z: algebraic variables at the collocation points (N, c, nz); u: controls (N, nu).
    """

    name: str
    t0: float
    duration: float
    degree: int
    scheme: str
    tau: np.ndarray
    x: np.ndarray
    xc: np.ndarray
    z: np.ndarray
    u: np.ndarray

    @property
    def intervals(self) -> int:
        """Number of intervals N."""
        return int(self.u.shape[0])

    @property
    def h(self) -> float:
        """Interval length [s]."""
        return self.duration / self.intervals

    @property
    def times(self) -> np.ndarray:
        """Phase-local times of the boundary states x [s], (N + 1,)."""
        return np.arange(self.intervals + 1) * self.h

    @property
    def collocation_times(self) -> np.ndarray:
        """Phase-local times of the collocation points [s], (N, c)."""
        return (np.arange(self.intervals)[:, None] + self.tau[None, :]) * self.h

    def _locate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tol = 1e-9 * max(1.0, self.duration)
        if np.any(t < -tol) or np.any(t > self.duration + tol):
            raise TimeOutOfRangeError(
                f"phase {self.name!r}: sample times must lie in [0, {self.duration}] [s]"
                f" (phase-local), got range [{t.min()}, {t.max()}]"
            )
        s = np.clip(t, 0.0, self.duration) / self.h
        k = np.minimum(np.floor(s).astype(int), self.intervals - 1)
        return k, s - k

    def sample(self, t: float | np.ndarray) -> Sample:
        """States (collocation polynomial), controls (piecewise constant, right-continuous)
        and algebraic variables (Lagrange polynomial through the collocation points) at the
        phase-local times ``t`` [s]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k, s = self._locate(t)
        nodes = np.concatenate([[0.0], self.tau])
        nx, nz = self.x.shape[1], self.z.shape[2]
        xs = np.empty((t.size, nx))
        zs = np.empty((t.size, nz))
        for i in range(t.size):
            pts = np.vstack([self.x[k[i]][None, :], self.xc[k[i]]])  # (c+1, nx)
            xs[i] = lagrange_matrix(nodes, np.array([s[i]]))[0] @ pts
            zs[i] = lagrange_matrix(self.tau, np.array([s[i]]))[0] @ self.z[k[i]] if nz else []
        return Sample(t=t, x=xs, u=self.u[k].copy(), z=zs)

    def to_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        """Arrays of the phase under keys ``prefix + name``."""
        return {prefix + k: np.asarray(getattr(self, k)) for k in ("tau", "x", "xc", "z", "u")}


@dataclass
class Solution:
    """Result of :func:`biped_opt.ocp.solve`, whatever the outcome.

    Attributes:
        status: :class:`Status`; ``return_status``: IPOPT's raw string (or the exception text).
        iterations, cost, max_constraint_violation, constraint_violations (per block).
        timings: :class:`Timings`.
        w, lam_x, lam_g, g: raw primal / dual / constraint vectors.
        phases: name -> :class:`PhaseTrajectory`; parameters: name -> array;
        durations: phase name -> [s]; impulses: transition name -> array.
        signature: layout signature of the NLP (used to check warm starts).
    """

    status: Status
    return_status: str
    iterations: int
    cost: float
    max_constraint_violation: float
    constraint_violations: dict[str, float]
    timings: Timings
    w: np.ndarray
    lam_x: np.ndarray | None
    lam_g: np.ndarray | None
    g: np.ndarray
    phases: dict[str, PhaseTrajectory]
    parameters: dict[str, np.ndarray]
    durations: dict[str, float]
    impulses: dict[str, np.ndarray]
    signature: list[tuple[str, str, int]] = field(default_factory=list)

    @property
    def success(self) -> bool:
        """True for OPTIMAL or ACCEPTABLE."""
        return self.status in (Status.OPTIMAL, Status.ACCEPTABLE)

    @property
    def solve_time_s(self) -> float:
        """Wall time of the IPOPT call [s]."""
        return self.timings.t_wall_total

    @property
    def total_duration(self) -> float:
        """Sum of the phase durations [s]."""
        return float(sum(self.durations.values()))

    def phase(self, phase: Any) -> PhaseTrajectory:
        """Trajectory of a phase given by object (anything with ``.name``) or name."""
        name = getattr(phase, "name", phase)
        if name not in self.phases:
            raise ProblemDefinitionError(
                f"no phase {name!r} in the solution; phases: {list(self.phases)}"
            )
        return self.phases[name]

    def worst_constraint(self) -> tuple[str, float]:
        """(block name, violation) of the most violated constraint block."""
        if not self.constraint_violations:
            return ("", 0.0)
        name = max(self.constraint_violations, key=self.constraint_violations.get)
        return name, self.constraint_violations[name]

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """(arrays, JSON-able metadata) describing the solution completely."""
        arrays: dict[str, np.ndarray] = {"w": self.w, "g": self.g}
        if self.lam_x is not None:
            arrays["lam_x"] = self.lam_x
        if self.lam_g is not None:
            arrays["lam_g"] = self.lam_g
        phases_meta = []
        for i, (name, tr) in enumerate(self.phases.items()):
            arrays.update(tr.to_arrays(f"phase{i}/"))
            phases_meta.append(
                {
                    "name": name,
                    "t0": tr.t0,
                    "duration": tr.duration,
                    "degree": tr.degree,
                    "scheme": tr.scheme,
                }
            )
        for i, (_, v) in enumerate(self.parameters.items()):
            arrays[f"parameter{i}"] = v
        for i, (_, v) in enumerate(self.impulses.items()):
            arrays[f"impulse{i}"] = v
        meta = {
            "format": _FORMAT,
            "status": self.status.value,
            "return_status": self.return_status,
            "iterations": int(self.iterations),
            "cost": float(self.cost),
            "max_constraint_violation": float(self.max_constraint_violation),
            "constraint_violations": {k: float(v) for k, v in self.constraint_violations.items()},
            "timings": {k: float(getattr(self.timings, k)) for k in Timings.__dataclass_fields__},
            "phases": phases_meta,
            "parameters": list(self.parameters),
            "impulses": list(self.impulses),
            "durations": {k: float(v) for k, v in self.durations.items()},
            "signature": [list(s) for s in self.signature],
        }
        return arrays, meta

    @classmethod
    def from_dict(cls, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> Solution:
        """Inverse of :meth:`to_dict`."""
        if meta.get("format") != _FORMAT:
            raise ResultFileError(
                f"unknown solution format {meta.get('format')!r}; expected {_FORMAT!r}"
            )
        try:
            phases = {}
            for i, pm in enumerate(meta["phases"]):
                pre = f"phase{i}/"
                phases[pm["name"]] = PhaseTrajectory(
                    name=pm["name"],
                    t0=float(pm["t0"]),
                    duration=float(pm["duration"]),
                    degree=int(pm["degree"]),
                    scheme=str(pm["scheme"]),
                    tau=np.asarray(arrays[pre + "tau"]),
                    x=np.asarray(arrays[pre + "x"]),
                    xc=np.asarray(arrays[pre + "xc"]),
                    z=np.asarray(arrays[pre + "z"]),
                    u=np.asarray(arrays[pre + "u"]),
                )
            return cls(
                status=Status(meta["status"]),
                return_status=str(meta["return_status"]),
                iterations=int(meta["iterations"]),
                cost=float(meta["cost"]),
                max_constraint_violation=float(meta["max_constraint_violation"]),
                constraint_violations=dict(meta["constraint_violations"]),
                timings=Timings(**meta["timings"]),
                w=np.asarray(arrays["w"]),
                lam_x=np.asarray(arrays["lam_x"]) if "lam_x" in arrays else None,
                lam_g=np.asarray(arrays["lam_g"]) if "lam_g" in arrays else None,
                g=np.asarray(arrays["g"]),
                phases=phases,
                parameters={
                    n: np.asarray(arrays[f"parameter{i}"]) for i, n in enumerate(meta["parameters"])
                },
                durations={k: float(v) for k, v in meta["durations"].items()},
                impulses={
                    n: np.asarray(arrays[f"impulse{i}"]) for i, n in enumerate(meta["impulses"])
                },
                signature=[tuple(s) for s in meta["signature"]],
            )
        except KeyError as exc:
            raise ResultFileError(f"solution data incomplete: missing {exc}") from None

    def save(self, path: str | Path) -> Path:
        """Write to a ``.npz`` file (arrays + JSON metadata); returns the path."""
        path = Path(path)
        arrays, meta = self.to_dict()
        with open(path, "wb") as fh:
            np.savez_compressed(fh, __metadata__=np.array(json.dumps(meta)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Solution:
        """Read a file written by :meth:`save`."""
        path = Path(path)
        if not path.is_file():
            raise ResultFileError(f"solution file {path} does not exist")
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files if k != "__metadata__"}
                meta = json.loads(str(data["__metadata__"]))
        except (OSError, ValueError, KeyError) as exc:
            raise ResultFileError(f"{path} is not a saved Solution: {exc}") from None
        return cls.from_dict(arrays, meta)
