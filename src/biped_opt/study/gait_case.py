"""One case of a gait study: :func:`solve_case` solves it with the gait solver.

:class:`CaseSolver` is the ``solve_case(case, warm_start) -> CaseResult`` of
:func:`biped_opt.study.sweep.run_sweep` for gaits: it loads the robot named by ``case.robot``
once per process, solves the gait of the case (walking or running, rigid or series-elastic, at
the case's speed [m/s] and clearance f_h [m]; eq. (7) cost, eq. (14) stride law), verifies it by
numeric re-simulation and returns the record of the case and the :class:`GaitResult` as payload.

Payloads are stored by :data:`GAIT_PAYLOAD`: the full result folder (``result.json`` +
``result.npz``) goes to ``out_dir/results/<case id>/`` and the payload file the sweep engine
asks for (``out_dir/cases/<case id>.payload.json``) is a small pointer to that folder.  Figures
read the trajectories from those folders.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from biped_opt.errors import BipedOptError, ResultFileError
from biped_opt.gaits.builder import build_gait
from biped_opt.gaits.refine import MESH_CHECK_ROUNDS, Refinement, solve_resolved
from biped_opt.gaits.solve import DEFAULT_SOLVER, GaitRequest, solve_gait
from biped_opt.ocp.time_budget import check_seconds, time_budget
from biped_opt.results import GaitResult
from biped_opt.results.library import nearest_result
from biped_opt.results.verification import DRIFT_LIMIT
from biped_opt.study.chain import CaseResult
from biped_opt.study.grid import Case
from biped_opt.study.payloads import PayloadIO
from biped_opt.study.settings import StudySettings, load_study_robot
from biped_opt.vocabulary import Actuation, Status, is_converged

__all__ = [
    "CHECKPOINTS_DIR",
    "CHECKPOINT_START",
    "DRIFT_LIMIT",
    "GAIT_PAYLOAD",
    "RESULTS_DIR",
    "CaseSolver",
    "ColdStart",
    "case_record",
    "checkpoint_folder",
    "load_case_result",
    "result_dir",
    "same_cold_start",
    "solve_case",
    "start_key",
]

RESULTS_DIR = "results"


_RECORD_KEYS = (
    "status",
    "ipopt_status",
    "cot",
    "mechanical_cot",
    "stiffness",
    "iterations",
    "solve_time_s",
    "switch_time",
    "max_constraint_violation",
    "worst_constraint",
    "step_length",
    "half_period",
    "build_time_s",
    "warm_started",
    "resumed_from_checkpoint",
)
_VERIFY_KEYS = (
    "resim_drift_local",
    "fine_defect_max",
    "resim_drift_halfcycle",
    "resim_halfcycle_completed",
    "loop_gap",
    "loops_closed",
)


def case_record(meta: Mapping[str, Any]) -> dict[str, Any]:
    """The case record of a solved gait from its :class:`GaitResult`'s ``meta``.

    ``status``, ``cot`` [-], ``stiffness`` [N m/rad] per joint (None when rigid), ``kzz`` =
    ``{mean, min, max}`` of the stance leg's K_zz [N/m] (eq. (15); None when rigid),
    ``iterations``, ``solve_time_s`` [s] (IPOPT), ``switch_time`` t_s [s],
    ``max_constraint_violation`` and, from the verification (None when it did not run),
    ``resim_drift_local`` [mixed state units] and ``fine_defect_max``; for a refined solve
    (:func:`~biped_opt.gaits.refine.solve_resolved`) ``resolved``, the final ``mesh``
    (intervals, degree) and ``refinement_rounds``; for a mesh-checked one also
    ``mesh_independent``.
    """
    record = {k: meta.get(k) for k in _RECORD_KEYS}
    kzz = meta.get("kzz")
    record["kzz"] = (
        {s: kzz.get(s) for s in ("mean", "min", "max")} if isinstance(kzz, Mapping) else None
    )
    verification = meta.get("verification")
    for key in _VERIFY_KEYS:
        record[key] = verification.get(key) if isinstance(verification, Mapping) else None
    if isinstance(meta.get("homotopy"), Mapping):
        record["homotopy"] = dict(meta["homotopy"])
    record["solver_wall_time_s"] = meta.get("wall_time_s")
    rounds = meta.get("mesh_refinement")
    if isinstance(rounds, list) and rounds:
        record["resolved"] = meta.get("resolved")
        record["mesh"] = {"intervals": rounds[-1]["intervals"], "degree": rounds[-1]["degree"]}
        record["refinement_rounds"] = len(rounds) - 1
        if "mesh_independent" in meta:
            record["mesh_independent"] = bool(meta["mesh_independent"])
    return record


@dataclass(frozen=True)
class ColdStart:
    """A start from the default initial guess with some gait options changed (no neighbour).

    Attributes:
        label: the start's origin in the case record (also its key), e.g. ``"cold k0=5"``.
        overrides: ``(GaitOptions field, value)`` pairs applied to the study's gait options.
    """

    label: str
    overrides: tuple[tuple[str, Any], ...] = ()

    @property
    def id(self) -> str:
        """The start's source in the record (the label: there is no neighbouring case)."""
        return self.label


CHECKPOINTS_DIR = "checkpoints"
"""Sub-folder of a study folder with the last converged refinement round of each unfinished
solve of a case, one result folder per start (``checkpoints/<case id>/<start>/``,
:func:`checkpoint_folder`)."""

CHECKPOINT_START = "checkpoint_start"
"""Key of a checkpoint's ``meta`` holding the :func:`start_key` of the solve that wrote it."""


def start_key(warm_start: Any) -> str:
    """What a case's solve starts from, as a string: ``"default"`` (the default guess),
    ``"cold <label>"`` (a :class:`ColdStart`) or ``"gait <actuation> <speed> <clearance> <cot>"``
    for a solved gait (``primal`` appended when it carries no duals)."""
    if warm_start is None:
        return "default"
    if isinstance(warm_start, ColdStart):
        return f"cold {warm_start.label}"
    meta = getattr(warm_start, "meta", None) or {}
    fields = [
        getattr(meta.get(k), "value", meta.get(k))
        for k in ("actuation", "speed", "clearance", "cot")
    ]
    words = ["?" if f is None else f"{f:.12g}" if isinstance(f, float) else str(f) for f in fields]
    solution = getattr(warm_start, "solution", None)
    primal = getattr(solution, "lam_x", None) is None
    return " ".join(["gait", *words] + (["primal"] if primal else []))


def checkpoint_folder(case_folder: str | os.PathLike, start: str) -> Path:
    """The checkpoint folder of the solves of a case from ``start`` (:func:`start_key`) inside
    the case's checkpoint folder: each start keeps its own, so a cold retry after a failed warm
    start, or another start of the multi-start pass, neither continues nor replaces another
    start's refinement."""
    name = re.sub(r"[^A-Za-z0-9.]+", "-", start).strip("-")
    digest = hashlib.sha256(start.encode()).hexdigest()[:8]
    return Path(case_folder) / (name if start == "default" else f"{name[:60]}-{digest}")


def _load_checkpoint(folder: Path, start: str = "default") -> GaitResult | None:
    """The checkpoint in ``folder`` of a refinement from ``start`` (None when absent, damaged
    or written by a solve from another start)."""
    if not folder.is_dir():
        return None
    try:
        result = GaitResult.load(folder)
    except BipedOptError:  # a torn or damaged checkpoint: solve the case afresh
        return None
    rounds = result.meta.get("mesh_refinement")
    if result.meta.pop(CHECKPOINT_START, None) != start:  # the key is the checkpoint's only
        return None
    return result if isinstance(rounds, list) and rounds and result.success else None


def _save_checkpoint(result: GaitResult, folder: Path, start: str = "default") -> None:
    """Replace the checkpoint in ``folder`` with ``result``, a round of a refinement from
    ``start`` (written beside it, then moved)."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = folder.with_name(f"{folder.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    result.meta[CHECKPOINT_START] = start
    try:
        result.save(tmp)
    finally:
        del result.meta[CHECKPOINT_START]
    shutil.rmtree(folder, ignore_errors=True)
    os.replace(tmp, folder)


def _remove_checkpoint(folder: Path) -> None:
    """Remove a start's checkpoint, and the case's checkpoint folder once it is empty."""
    shutil.rmtree(folder, ignore_errors=True)
    try:
        folder.parent.rmdir()
    except OSError:  # other starts' checkpoints remain (or it is gone already)
        pass


def solve_case(
    case: Case,
    warm_start: Any,
    settings: StudySettings | None = None,
    checkpoint: str | os.PathLike | None = None,
) -> CaseResult:
    """Solve one case of the study with :func:`biped_opt.gaits.solve.solve_gait`.

    Args:
        case: the case (gait, actuation, speed [m/s], clearance f_h [m], robot).
        warm_start: the predecessor's :class:`~biped_opt.results.GaitResult`, None (the
            default initial guess; soft gaits are then seeded by the rigid gait) or a
            :class:`ColdStart` (the default guess with its gait options changed).
        settings: solve settings (default :class:`StudySettings`).
        checkpoint: the case's folder for the mesh refinement's checkpoints (refined solves
            only): each converged round that another round follows is saved in the
            sub-folder of the solve's start (:func:`checkpoint_folder`), and a solve from the
            same start that finds one (an interrupted study, a case that
            spent its time limit, solved again with ``--retry-failed``) goes on from that round
            instead of starting from ``warm_start`` (the record's ``resumed_from_checkpoint``
            gives the round's mesh and the rounds before it).  The start's folder is removed
            when the solve converges.  None: no checkpoint.

    Returns:
        ``CaseResult(record, payload)``: the record of :func:`case_record` and the GaitResult
        (with ``meta["case_id"]``), also when IPOPT did not converge (then ``status`` says so).
        A case whose refinement the time limit cut is ``max_time`` with ``last_round_status``;
        ``resumable`` is True when its checkpoint was kept (a later run goes on from it).
    """
    settings = settings or StudySettings()
    robot = load_study_robot(case.robot, settings)
    options = settings.gait_options()
    if isinstance(warm_start, ColdStart):
        options = replace(options, **dict(warm_start.overrides))
    solver = replace(DEFAULT_SOLVER, max_iter=int(settings.max_iter))
    seed = warm_start if isinstance(warm_start, GaitResult) else None
    request = GaitRequest(case.gait, case.actuation, case.speed, case.clearance)
    folder = None  # this start's checkpoint folder (refined solves with a checkpoint only)
    if settings.refine and settings.verify:  # refinement judges the verified drift
        refinement = (
            Refinement(max_rounds=MESH_CHECK_ROUNDS, mesh_check=True, order=settings.refine_order)
            if settings.mesh_check
            else Refinement(order=settings.refine_order)
        )
        start = start_key(warm_start)
        folder = None if checkpoint is None else checkpoint_folder(checkpoint, start)
        resume = None if folder is None else _load_checkpoint(folder, start)
        result = solve_resolved(
            robot,
            request,
            options,
            solver,
            seed,
            refinement,
            on_round=None if folder is None else (lambda r: _save_checkpoint(r, folder, start)),
            resume=resume,
        )
        if resume is not None:
            rounds = resume.meta["mesh_refinement"]
            result.meta["resumed_from_checkpoint"] = {
                "intervals": rounds[-1]["intervals"],
                "degree": rounds[-1]["degree"],
                "rounds": len(rounds),
            }
        cut = bool(result.meta.get("refinement_cut"))
        if folder is not None and result.success and not cut:
            _remove_checkpoint(folder)
    else:
        result = solve_gait(
            robot, request, options, solver, warm_start=seed, verify=settings.verify
        )
    result.meta["case_id"] = case.id
    result.meta["study_settings"] = settings.to_dict()
    record = case_record(result.meta)
    if result.meta.get("refinement_cut"):
        # the time limit stopped the refinement before a round its last mesh asked for: the
        # case is unfinished (max_time, solved on with --retry-failed from its checkpoint),
        # whatever the status of that mesh's solve
        record["last_round_status"] = record["status"]
        record["status"] = Status.MAX_TIME.value
        record["resumable"] = folder is not None and folder.is_dir()
    return CaseResult(record=record, payload=result)


@dataclass(frozen=True)
class CaseSolver:
    """Picklable ``solve_case(case, warm_start) -> CaseResult`` bound to study settings.

    Attributes:
        settings: the study's solve settings.
        time_limit: wall time [s] the solver calls of one call may take in all (one solve of
            a case: the chain's warm-started one, its cold retry, a multi-start start;
            :func:`~biped_opt.ocp.time_budget.time_budget`); a solve that spends it ends
            ``max_time``.  None: no limit.  It is not a setting of the folder: a resumed study
            may use another.
        library: a folder of solved gaits (:mod:`biped_opt.results.library`): a case called
            without a warm start (the first of its chain, one whose predecessors all failed,
            or the retry after a failed warm start) starts from its nearest gait there, and
            from the default guess when that solve fails; the record's ``library_start``
            names the gait (relative to the library), its status and whether the default start
            followed.  None: the default guess.  Not a setting of the folder.
        checkpoints: the folder of the cases' refinement checkpoints (``checkpoint`` of
            :func:`solve_case`: ``<checkpoints>/<case id>/``); None: no checkpoints.
    """

    settings: StudySettings = field(default_factory=StudySettings)
    time_limit: float | None = None
    library: str | None = None
    checkpoints: str | None = None

    def __post_init__(self) -> None:
        check_seconds(self.time_limit)  # now, not in a worker
        if self.library is not None and not Path(self.library).expanduser().is_dir():
            raise ResultFileError(
                f"warm-start library {self.library!r} is not a folder; give a folder of solved "
                "gaits (a study folder, a folder of `biped-opt solve` outputs)"
            )

    def __call__(self, case: Case, warm_start: Any) -> CaseResult:
        if warm_start is None and self.library is not None:
            return self._from_library(case)
        with time_budget(self.time_limit):
            return solve_case(case, warm_start, self.settings, self._checkpoint(case))

    def _checkpoint(self, case: Case) -> Path | None:
        return None if self.checkpoints is None else Path(self.checkpoints) / case.id

    def _from_library(self, case: Case) -> CaseResult:
        """A case without a warm start: from the library's nearest gait, then (when that fails
        or the library has none) from the default guess; each solve has the time limit.  A
        library start cut by the time limit with its checkpoint kept (``resumable``) is not
        followed by the default start: a later run goes on from the checkpoint."""
        robot = load_study_robot(case.robot, self.settings)
        root = Path(self.library).expanduser()
        try:
            entry = nearest_result(
                root, robot, case.gait, case.actuation, case.speed, case.clearance
            )
            seed = GaitResult.load(entry.folder)
        except BipedOptError as exc:  # nothing usable: the default guess
            reason = str(exc).replace(str(root), root.name)  # no machine path in the record
            start = {"library": root.name, "result": None, "reason": reason}
            seed = None
        else:
            start = {"library": root.name, "result": entry.folder.relative_to(root).as_posix()}
        result = None
        if seed is not None:
            with time_budget(self.time_limit):
                result = solve_case(case, seed, self.settings, self._checkpoint(case))
            start["status"] = result.record["status"]
        resumable = result is not None and bool(result.record.get("resumable"))
        if not resumable and (result is None or not is_converged(result.record["status"])):
            with time_budget(self.time_limit):
                result = solve_case(case, None, self.settings, self._checkpoint(case))
            start["then_default_start"] = seed is not None
        result.record["library_start"] = start
        return result

    def same_start(self, case: Case, start: ColdStart) -> bool:
        """Whether ``start`` is the case's default cold start once its guess is clipped to the
        bounds: a stiffness guess above every pair's mesh cap (slow soft gaits) becomes the
        caps, as the default guess does, and the solve would repeat the cold one."""
        return same_cold_start(case, start, self.settings)


def same_cold_start(case: Case, start: ColdStart, settings: StudySettings) -> bool:
    """See :meth:`CaseSolver.same_start` (only a ``stiffness_guess`` override is compared)."""
    overrides = dict(start.overrides)
    if case.actuation != Actuation.SOFT or set(overrides) != {"stiffness_guess"}:
        return False
    options = settings.gait_options()
    robot = load_study_robot(case.robot, settings)
    gp = build_gait(robot, case.gait, case.actuation, case.speed, case.clearance, options)
    (k,) = [p for p in gp.problem.parameters if p.name == "stiffness"]
    lo, hi = (np.asarray(a, dtype=float) for a in k.arrays()[:2])
    mine = np.clip(float(overrides["stiffness_guess"]), lo, hi)
    default = np.clip(float(options.stiffness_guess), lo, hi)
    return bool(np.array_equal(mine, default))


# ----------------------------------------------------------------------------------------------
# Payloads: a result folder per case


def _results_root(payload_file: Path) -> Path:
    # Payload files live in out_dir/cases/ (biped_opt.study.sweep.payload_path).
    return Path(payload_file).resolve().parent.parent / RESULTS_DIR


def _save_gait_payload(payload: Any, path: Path) -> None:
    case_id = payload.meta.get("case_id")
    if not isinstance(case_id, str) or not case_id:
        raise ResultFileError(
            "the GaitResult has no meta['case_id']; it was not made by solve_case"
        )
    folder = _results_root(path) / case_id
    payload.save(folder)
    pointer = {"result_dir": f"{RESULTS_DIR}/{case_id}", "status": payload.status}
    Path(path).write_text(json.dumps(pointer) + "\n", encoding="utf-8")


def _load_gait_payload(path: Path) -> GaitResult:
    pointer = json.loads(Path(path).read_text(encoding="utf-8"))
    return GaitResult.load(Path(path).resolve().parent.parent / pointer["result_dir"])


#: Payload storage of gait studies: result folder ``out_dir/results/<case id>/`` + pointer file.
GAIT_PAYLOAD = PayloadIO(_save_gait_payload, _load_gait_payload, ".json")


def result_dir(out_dir: str | os.PathLike, case: Case | str) -> Path:
    """``out_dir/results/<case id>/``: the saved :class:`GaitResult` of a case."""
    case_id = case if isinstance(case, str) else case.id
    return Path(out_dir) / RESULTS_DIR / case_id


def load_case_result(out_dir: str | os.PathLike, case: Case | str) -> GaitResult:
    """The saved :class:`~biped_opt.results.GaitResult` of a case (ResultFileError if none)."""
    return GaitResult.load(result_dir(out_dir, case))
