"""Validation of a result's metadata and arrays against each other (used by every reader).

:func:`check_result` checks the schema of result.json (format and format version, keys, value
types and ranges), its typed records (the metrics, active bounds and verification parse as
:class:`~biped_opt.results.GaitMetrics`, :class:`~biped_opt.results.ActiveBounds` and
:class:`~biped_opt.results.verification.Verification`), the solution block, the arrays of
result.npz (present, numeric, finite, of the shapes that the json's state sizes, phase degrees
and collocation schemes imply) and their consistency: the phase durations add up to
``half_period``, the knots ``tau`` are the collocation points of the recorded degree and scheme,
both files carry the same ``result_id``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from biped_opt.errors import DamagedResultError
from biped_opt.ocp.solution import Timings
from biped_opt.results.fields import PARSE_ERRORS
from biped_opt.results.metrics import ActiveBounds, GaitMetrics
from biped_opt.results.verification import Verification
from biped_opt.vocabulary import Actuation, Gait, Status

FORMAT = "biped_opt.gait/1"
"""The kind of file: a biped_opt gait result (its layout of json and npz)."""
FORMAT_VERSION = 2
"""Version of the content of result.json within :data:`FORMAT`.  1: files without a
``format_version`` key (metadata written as collected); 2: written from the typed records
(:class:`~biped_opt.results.metrics.GaitMetrics`, :class:`~biped_opt.results.verification.
Verification`), every metric key present (null when not measured).  Both are read."""
SOLUTION_FORMAT = "biped_opt.ocp.Solution/1"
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
STATE_KEYS = ("nq", "nv", "na", "phases", "solution")
MAX_DEGREE = 9
_TIME_TOL = 1e-6
_SCHEMES = ("radau", "legendre")
_ID_KEY = "meta.result_id"


def _fail(path: Path, message: str) -> DamagedResultError:
    return DamagedResultError(f"{path}: {message}")


def _number(path: Path, owner: dict, key: str, *, minimum: float | None = None, strict=False):
    value = owner.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(path, f"{key} is {value!r}; valid: a finite number")
    if minimum is not None and (value < minimum or (strict and value == minimum)):
        rel = ">" if strict else ">="
        raise _fail(path, f"{key} is {value!r}; valid: a number {rel} {minimum}")
    return float(value)


def _count(path: Path, owner: dict, key: str, low: int = 0, high: int | None = None) -> int:
    value = owner.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise _fail(path, f"{key} is {value!r}; valid: an integer >= {low}")
    if high is not None and value > high:
        raise _fail(path, f"{key} is {value!r}; valid: an integer <= {high}")
    return value


def check_schema(meta: dict[str, Any], path: Path) -> None:
    """Format version, required keys and the types and ranges of the top-level fields."""
    fmt = meta.get("format")
    if fmt != FORMAT:
        if isinstance(fmt, str) and fmt.startswith("biped_opt.gait/"):
            raise _fail(path, f"format {fmt!r} is another version; this version reads {FORMAT!r}")
        raise _fail(path, f"format is {fmt!r}, not {FORMAT!r}: not a biped_opt gait result")
    version = meta.get("format_version", 1)
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise _fail(path, f"format_version is {version!r}; valid: an integer >= 1")
    if version > FORMAT_VERSION:
        raise _fail(
            path,
            f"format_version {version} is from a newer biped_opt; this version reads "
            f"1 to {FORMAT_VERSION}",
        )
    missing = [k for k in (*REQUIRED_KEYS, *STATE_KEYS) if k not in meta]
    if missing:
        raise _fail(path, f"lacks the keys {missing}; a complete result has {list(REQUIRED_KEYS)}")
    statuses = [s.value for s in Status]
    if meta["status"] not in statuses:
        raise _fail(path, f"status is {meta['status']!r}; valid: one of {statuses}")
    for key, kind in (("gait", Gait), ("actuation", Actuation)):
        valid = [m.value for m in kind]
        if meta[key] not in valid:
            raise _fail(path, f"{key} is {meta[key]!r}; valid: one of {list(valid)}")
    _number(path, meta, "half_period", minimum=0.0, strict=True)
    _number(path, meta, "speed", minimum=0.0, strict=True)
    _number(path, meta, "step_length", minimum=0.0, strict=True)
    _number(path, meta, "clearance", minimum=0.0)
    for key in ("nq", "nv"):
        _count(path, meta, key, low=1)
    _count(path, meta, "na")
    for key in ("cot", "switch_time", "solve_time_s", "max_constraint_violation"):
        value = meta[key]
        if value is not None and (isinstance(value, bool) or not isinstance(value, int | float)):
            raise _fail(path, f"{key} is {value!r}; valid: a number or null")
    _count(path, meta, "iterations")
    if meta["stiffness"] is not None and not isinstance(meta["stiffness"], dict):
        raise _fail(path, f"stiffness is {meta['stiffness']!r}; valid: null or joint -> N m/rad")
    if not isinstance(meta["solution"], dict):
        raise _fail(path, f"solution is a {type(meta['solution']).__name__}, not an object")


def check_phases(meta: dict[str, Any], path: Path) -> list[dict[str, Any]]:
    """The phase records of result.json and of its solution block agree with half_period."""
    T = float(meta["half_period"])
    phases, sol = meta["phases"], meta["solution"]
    if sol.get("format") != SOLUTION_FORMAT:
        raise _fail(path, f"solution.format is {sol.get('format')!r}; valid: {SOLUTION_FORMAT!r}")
    sol_phases = sol.get("phases")
    if not isinstance(phases, list) or not phases or not isinstance(sol_phases, list):
        raise _fail(path, "phases must be a non-empty list of phase records")
    if len(sol_phases) != len(phases):
        raise _fail(path, f"{len(phases)} phases but the solution has {len(sol_phases)}")
    for key in ("durations", "timings"):
        if not isinstance(sol.get(key), dict):
            raise _fail(path, f"solution.{key} is {sol.get(key)!r}; valid: an object")
    for key in ("parameters", "impulses", "signature"):
        if not isinstance(sol.get(key), list):
            raise _fail(path, f"solution.{key} is {sol.get(key)!r}; valid: a list")
    _check_solution_fields(sol, path)
    t = 0.0
    for i, (ph, sp) in enumerate(zip(phases, sol_phases, strict=True)):
        if not isinstance(ph, dict) or not isinstance(sp, dict) or ph.get("name") != sp.get("name"):
            raise _fail(path, f"phase {i} record {ph!r} does not match the solution's {sp!r}")
        start, end = _number(path, ph, "start"), _number(path, ph, "end")
        duration = _number(path, sp, "duration", minimum=0.0)
        _number(path, sp, "t0")
        _count(path, sp, "degree", low=1, high=MAX_DEGREE)
        if sp.get("scheme") not in _SCHEMES:
            raise _fail(
                path, f"phase {sp['name']!r} scheme {sp.get('scheme')!r}; valid: {_SCHEMES}"
            )
        if abs(start - t) > _TIME_TOL or abs(end - start - duration) > _TIME_TOL:
            raise _fail(
                path,
                f"phase {ph['name']!r} spans [{start}, {end}] s but the solution's phases give "
                f"[{t}, {t + duration}] s",
            )
        t += duration
    if abs(t - T) > _TIME_TOL * max(1.0, T):
        raise _fail(path, f"half_period is {T} s but the phases last {t:.6g} s in total")
    return sol_phases


def _is_number_or_null(value: Any) -> bool:
    return value is None or (isinstance(value, int | float) and not isinstance(value, bool))


def _check_solution_fields(sol: dict[str, Any], path: Path) -> None:
    """Types of the solution block's fields (what ``Solution.from_dict`` reads)."""
    for key in ("parameters", "impulses"):
        if not all(isinstance(n, str) for n in sol[key]):
            raise _fail(path, f"solution.{key} is {sol[key]!r}; valid: a list of names")
    for entry in sol["signature"]:
        if not (isinstance(entry, list) and len(entry) == 3 and isinstance(entry[2], int)):
            raise _fail(path, f"solution.signature entry {entry!r}; valid: [owner, block, size]")
    for key in ("durations", "timings", "constraint_violations"):
        values = sol.get(key, {})
        if not isinstance(values, dict) or not all(map(_is_number_or_null, values.values())):
            raise _fail(path, f"solution.{key} is {values!r}; valid: names -> numbers")
    durations = sol["durations"]
    names = [p.get("name") if isinstance(p, dict) else None for p in sol["phases"]]
    if not all(isinstance(n, str) for n in names):
        raise _fail(path, f"solution.phases names {names!r}; valid: phase names")
    if sorted(durations) != sorted(names) or None in durations.values():
        raise _fail(path, f"solution.durations {durations!r} do not match the phases {names}")
    timing_keys = set(Timings.__dataclass_fields__)
    if not set(sol["timings"]) <= timing_keys:
        raise _fail(
            path, f"solution.timings has unknown keys {sorted(set(sol['timings']) - timing_keys)}"
        )
    for key in ("cost", "max_constraint_violation"):
        if not _is_number_or_null(sol.get(key)):
            raise _fail(path, f"solution.{key} is {sol.get(key)!r}; valid: a number or null")
    if sol.get("status") not in [s.value for s in Status]:
        raise _fail(path, f"solution.status is {sol.get('status')!r}; valid: a solver status")
    if not isinstance(sol.get("iterations", 0), int) or not isinstance(
        sol.get("return_status", ""), str
    ):
        raise _fail(path, "solution.iterations / return_status have the wrong types")


def _array(path: Path, arrays: dict, key: str, ndim: int, finite: bool = True) -> np.ndarray:
    if key not in arrays:
        raise _fail(path, f"array {key!r} is missing")
    a = arrays[key]
    if a.dtype.kind not in "fiu" or a.ndim != ndim:
        raise _fail(
            path, f"array {key!r} has dtype {a.dtype} and shape {a.shape}; valid: {ndim}-D numbers"
        )
    if finite and not np.all(np.isfinite(a)):
        raise _fail(path, f"array {key!r} holds {int(np.sum(~np.isfinite(a)))} non-finite values")
    return a


def check_arrays(
    meta: dict[str, Any], arrays: dict[str, np.ndarray], jpath: Path, npath: Path
) -> None:
    """Every array the json implies exists with the right shape and finite values."""
    sol_phases = check_phases(meta, jpath)
    nq, nv, na = int(meta["nq"]), int(meta["nv"]), int(meta["na"])
    nx = nq + nv + (2 * na if meta["actuation"] == Actuation.SOFT else 0)
    for i, sp in enumerate(sol_phases):
        pre = f"solution.phase{i}/"
        tau = _array(npath, arrays, pre + "tau", 1)
        c = int(sp["degree"])
        expected = np.array(ca.collocation_points(c, sp["scheme"]), dtype=float)
        if tau.shape != expected.shape or not np.allclose(tau, expected, atol=1e-9):
            raise _fail(
                npath,
                f"phase {sp['name']!r}: knots tau {np.round(tau, 6).tolist()} are not the "
                f"{sp['scheme']} points of degree {c} recorded in {jpath.name}",
            )
        u = _array(npath, arrays, pre + "u", 2)
        n = u.shape[0]
        shapes = {
            "x": ((n + 1, nx), _array(npath, arrays, pre + "x", 2)),
            "xc": ((n, c, nx), _array(npath, arrays, pre + "xc", 3)),
            "u": ((n, na), u),
        }
        z = _array(npath, arrays, pre + "z", 3)
        if n < 1 or z.shape[:2] != (n, c):
            raise _fail(npath, f"phase {sp['name']!r}: z has shape {z.shape}, u {u.shape}")
        for name, (shape, a) in shapes.items():
            if a.shape != shape:
                raise _fail(
                    npath,
                    f"phase {sp['name']!r}: {name} has shape {a.shape}; {jpath.name} (nq={nq}, "
                    f"nv={nv}, na={na}, {meta['actuation']}, degree {c}) implies {shape}",
                )
    _array(npath, arrays, "solution.w", 1)
    _array(npath, arrays, "solution.g", 1, finite=False)
    sol = meta["solution"]
    for kind, names in (("parameter", sol["parameters"]), ("impulse", sol["impulses"])):
        for i, _ in enumerate(names):
            _array(npath, arrays, f"solution.{kind}{i}", 1)
    if "samples.q" in arrays:
        t = _array(npath, arrays, "samples.t", 1)
        q = _array(npath, arrays, "samples.q", 2)
        if q.shape != (t.shape[0], nq):
            raise _fail(npath, f"samples.q has shape {q.shape}; valid: ({t.shape[0]}, {nq})")


def parse_typed_fields(
    meta: dict[str, Any],
) -> tuple[GaitMetrics, ActiveBounds, Verification | None]:
    """The typed records of a result's metadata (TypeError / ValueError when malformed)."""
    ver = meta.get("verification")
    return (
        GaitMetrics.from_meta(meta),
        ActiveBounds.from_dict(meta.get("active_bounds")),
        None if ver is None else Verification.from_dict(ver),
    )


def check_typed_fields(meta: dict[str, Any], path: Path) -> None:
    """The metrics, active bounds and verification of result.json parse as their records."""
    try:
        parse_typed_fields(meta)
    except PARSE_ERRORS as exc:
        raise _fail(path, str(exc)) from None


def check_result(
    meta: dict[str, Any], arrays: dict[str, np.ndarray], jpath: Path, npath: Path
) -> None:
    """All checks of this module; raises DamagedResultError naming the file and the field."""
    check_schema(meta, jpath)
    check_typed_fields(meta, jpath)
    check_arrays(meta, arrays, jpath, npath)
    json_id, npz_id = meta.get("result_id"), arrays.get(_ID_KEY)
    if json_id is not None or npz_id is not None:
        npz_text = str(npz_id) if npz_id is not None and npz_id.dtype.kind == "U" else None
        if json_id != npz_text:
            raise DamagedResultError(
                f"{jpath} (result_id {json_id!r}) and {npath.name} (result_id {npz_text!r}) "
                "come from different solves; solve the gait again into this folder"
            )
