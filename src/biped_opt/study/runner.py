"""The paper's study wired to the gait solver: one case = one :func:`~biped_opt.gaits.solve_gait`.

:class:`CaseSolver` is the ``solve_case(case, warm_start) -> CaseResult`` of
:func:`biped_opt.study.sweep.run_sweep` for gaits: it loads the robot named by ``case.robot``
once per process, solves the gait of the case (walking or running, rigid or series-elastic, at
the case's speed [m/s] and clearance f_h [m]; eq. (7) cost, eq. (14) stride law), verifies it by
numeric re-simulation and returns the record of the case and the :class:`GaitResult` as payload.

Payloads are stored by :data:`GAIT_PAYLOAD`: the full result folder (``result.json`` +
``result.npz``) goes to ``out_dir/results/<case id>/`` and the payload file the sweep engine
asks for (``out_dir/cases/<case id>.payload.json``) is a small pointer to that folder.  Figures
read the trajectories from those folders.

:func:`run_study` runs the sweep and writes ``summary.csv``, ``study.json``, ``figures/`` and
``REPORT.md`` (see :mod:`biped_opt.study.report`).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from biped_opt.errors import ProblemDefinitionError, ResultFileError
from biped_opt.gaits.verify import CONSISTENT_DRIFT
from biped_opt.study.analysis import summarize
from biped_opt.study.grid import Case
from biped_opt.study.sweep import CaseResult, PayloadIO, run_sweep
from biped_opt.study.table import Table, atomic_write_bytes, is_converged, read_record

__all__ = [
    "CaseSolver",
    "DRIFT_LIMIT",
    "GAIT_PAYLOAD",
    "RESULTS_DIR",
    "StudySettings",
    "case_record",
    "load_case_result",
    "result_dir",
    "run_study",
    "solve_case",
]

RESULTS_DIR = "results"
SETTINGS_FILE = "settings.json"

#: A converged case whose local re-simulation drift exceeds this is not dynamically consistent.
DRIFT_LIMIT = CONSISTENT_DRIFT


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
        intervals: collocation intervals of (first phase, second phase); None: the gait
            defaults (walk (24, 8), run (6, 30)).
        degree: collocation polynomial degree c.
        max_iter: IPOPT iteration limit of each solve.
        backend: symbolic multibody backend (``"auto"``, ``"pinocchio"``, ``"builtin"``).
        verify: re-simulate each converged gait with numeric Pinocchio.
        rotor_inertia, velocity_limit, min_phase_fraction: the :class:`GaitOptions` modelling
            choices of the same names.
        refine: solve each case with :func:`biped_opt.gaits.refine.solve_resolved` (finer
            meshes until no stiffness sits on a mesh cap and the drift is <= 1e-3; needs
            ``verify``).
    """

    robot: str = "softlegs"
    feet: tuple[str, ...] = ()
    pairs: tuple[str, ...] = ()
    sagittal: bool | None = None
    srdf: str | None = None
    motor_inertia: tuple[str, ...] = ()
    motor_damping: tuple[str, ...] = ()
    torque_limit: tuple[str, ...] = ()
    intervals: tuple[int, int] | None = None
    degree: int = 3
    max_iter: int = 1500
    backend: str = "auto"
    verify: bool = True
    rotor_inertia: str = "link"
    velocity_limit: float | None = None
    min_phase_fraction: float = 0.08
    refine: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "feet", tuple(self.feet))
        object.__setattr__(self, "pairs", tuple(self.pairs))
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
        if int(self.degree) < 1:
            raise ProblemDefinitionError(f"degree must be >= 1, got {self.degree!r}")
        if int(self.max_iter) < 0:
            raise ProblemDefinitionError(f"max_iter must be >= 0, got {self.max_iter!r}")

    def gait_options(self):
        """The :class:`~biped_opt.gaits.builder.GaitOptions` of every case."""
        from biped_opt.gaits.builder import GaitOptions

        return GaitOptions(
            intervals=self.intervals,
            degree=self.degree,
            backend=self.backend,
            rotor_inertia=self.rotor_inertia,
            velocity_limit=self.velocity_limit,
            min_phase_fraction=self.min_phase_fraction,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (tuples become lists)."""
        return json.loads(json.dumps(asdict(self)))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> StudySettings:
        """Inverse of :meth:`to_dict`."""
        d = dict(data)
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


def load_study_robot(robot: str, settings: StudySettings):
    """The robot ``robot`` loaded with the settings' feet/pairs/sagittal options, cached."""
    actuators = tuple(getattr(settings, name) for name in _ACTUATOR_OPTIONS)
    key = (robot, settings.feet, settings.pairs, settings.sagittal, settings.srdf, actuators)
    if key not in _ROBOTS:
        from biped_opt.model.cli_options import robot_arguments
        from biped_opt.model.loader import load_robot

        kwargs = robot_arguments(
            list(settings.feet),
            list(settings.pairs),
            settings.sagittal,
            settings.srdf,
            *(list(a) for a in actuators),
        )
        _ROBOTS[key] = load_robot(robot, **kwargs)
    return _ROBOTS[key]


# ----------------------------------------------------------------------------------------------
# One case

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
    """The case record (fields of issue 6 part 3) from a :class:`GaitResult`'s ``meta``.

    ``status``, ``cot`` [-], ``stiffness`` [N m/rad] per joint (None when rigid), ``kzz`` =
    ``{mean, min, max}`` of the stance leg's K_zz [N/m] (eq. (15); None when rigid),
    ``iterations``, ``solve_time_s`` [s] (IPOPT), ``switch_time`` t_s [s],
    ``max_constraint_violation`` and, from the verification (None when it did not run),
    ``resim_drift_local`` [mixed state units] and ``fine_defect_max``; for a refined solve
    (:func:`~biped_opt.gaits.refine.solve_resolved`) ``resolved``, the final ``mesh``
    (intervals, degree) and ``refinement_rounds``.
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
    return record


def solve_case(case: Case, warm_start: Any, settings: StudySettings | None = None) -> CaseResult:
    """Solve one case of the study with :func:`biped_opt.gaits.solve.solve_gait`.

    Args:
        case: the case (gait, actuation, speed [m/s], clearance f_h [m], robot).
        warm_start: the predecessor's :class:`~biped_opt.results.GaitResult` (or None: the
            default initial guess; soft gaits are then seeded by the rigid gait).
        settings: solve settings (default :class:`StudySettings`).

    Returns:
        ``CaseResult(record, payload)``: the record of :func:`case_record` and the GaitResult
        (with ``meta["case_id"]``), also when IPOPT did not converge (then ``status`` says so).
    """
    from dataclasses import replace

    from biped_opt.gaits.refine import solve_resolved
    from biped_opt.gaits.solve import DEFAULT_SOLVER, GaitRequest, solve_gait
    from biped_opt.results import GaitResult

    settings = settings or StudySettings()
    robot = load_study_robot(case.robot, settings)
    options = settings.gait_options()
    solver = replace(DEFAULT_SOLVER, max_iter=int(settings.max_iter))
    seed = warm_start if isinstance(warm_start, GaitResult) else None
    request = GaitRequest(case.gait, case.actuation, case.speed, case.clearance)
    if settings.refine and settings.verify:  # refinement judges the verified drift
        result = solve_resolved(robot, request, options, solver, warm_start=seed)
    else:
        result = solve_gait(
            robot, request, options, solver, warm_start=seed, verify=settings.verify
        )
    result.meta["case_id"] = case.id
    result.meta["study_settings"] = settings.to_dict()
    return CaseResult(record=case_record(result.meta), payload=result)


@dataclass(frozen=True)
class CaseSolver:
    """Picklable ``solve_case(case, warm_start) -> CaseResult`` bound to study settings."""

    settings: StudySettings = field(default_factory=StudySettings)

    def __call__(self, case: Case, warm_start: Any) -> CaseResult:
        return solve_case(case, warm_start, self.settings)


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


def _load_gait_payload(path: Path):
    from biped_opt.results import GaitResult

    pointer = json.loads(Path(path).read_text(encoding="utf-8"))
    return GaitResult.load(Path(path).resolve().parent.parent / pointer["result_dir"])


#: Payload storage of gait studies: result folder ``out_dir/results/<case id>/`` + pointer file.
GAIT_PAYLOAD = PayloadIO(_save_gait_payload, _load_gait_payload, ".json")


def result_dir(out_dir: str | os.PathLike, case: Case | str) -> Path:
    """``out_dir/results/<case id>/``: the saved :class:`GaitResult` of a case."""
    case_id = case if isinstance(case, str) else case.id
    return Path(out_dir) / RESULTS_DIR / case_id


def load_case_result(out_dir: str | os.PathLike, case: Case | str):
    """The saved :class:`~biped_opt.results.GaitResult` of a case (ResultFileError if none)."""
    from biped_opt.results import GaitResult

    return GaitResult.load(result_dir(out_dir, case))


# ----------------------------------------------------------------------------------------------
# The study


def _check_settings_file(out: Path, settings: StudySettings) -> None:
    """Refuse to resume a folder that was started with other solve settings."""
    path = out / SETTINGS_FILE
    mine = settings.to_dict()
    if path.exists():
        try:
            theirs = json.loads(path.read_text(encoding="utf-8"))
        except ValueError:
            theirs = None
        if isinstance(theirs, dict) and theirs != mine:
            diff = {k: (theirs.get(k), mine.get(k)) for k in mine if theirs.get(k) != mine.get(k)}
            raise ProblemDefinitionError(
                f"{out} holds a study solved with other settings (setting: (folder, this run)) "
                f"{diff}; run with the folder's settings to resume, or use another --out folder"
            )
        if isinstance(theirs, dict):
            return
    atomic_write_bytes(path, (json.dumps(mine, indent=1, sort_keys=True) + "\n").encode())


def _records(out: Path, cases: Sequence[Case]) -> dict[str, dict[str, Any]]:
    from biped_opt.study.sweep import case_path

    return {c.id: read_record(case_path(out, c)) for c in cases}


def _finite(x: Any) -> float | None:
    return float(x) if isinstance(x, (int, float)) and math.isfinite(x) else None


def _multistart_numbers(
    records: Mapping[str, Mapping[str, Any]], this_run: Mapping[str, Any] | None
) -> dict[str, Any]:
    """``{"multistart": ...}`` when a case has been polished (or the pass ran), else ``{}``."""
    from biped_opt.study.multistart import multistart_summary

    if this_run is None and not any(isinstance(r.get("starts"), list) for r in records.values()):
        return {}
    numbers = multistart_summary(records)
    if this_run is not None:
        numbers["this_run"] = dict(this_run)
    return {"multistart": numbers}


def run_study(
    out_dir: str | os.PathLike,
    cases: Iterable[Case],
    settings: StudySettings | None = None,
    workers: int | None = None,
    scheduler: Any = None,
    progress: bool = True,
    retry_failed: bool = False,
    multistart: bool = False,
    rounds: int = 2,
) -> dict[str, Any]:
    """Solve (or resume) a study and write its table, numbers, figures and report.

    Args:
        out_dir: study folder.  Outputs: ``cases/`` (one record per case, written as it
            finishes), ``results/<case id>/`` (the gaits), ``summary.csv``, ``study.json``,
            ``figures/`` (PNG + PDF), ``REPORT.md``, ``settings.json``.
        cases: the cases (e.g. :func:`biped_opt.study.grid.default_grid`), all of one robot.
        settings: solve settings (default :class:`StudySettings`).
        workers: local worker processes (None: CPU count); 1 solves in this process.
        scheduler: Dask scheduler address or client (None: local processes).
        progress: show a progress bar.
        retry_failed: solve the failed cases of the folder again (their old records are kept
            in ``cases/retried/``).
        multistart: after the sweep, polish every case from several starts and keep its best
            verified optimum (:func:`biped_opt.study.multistart.run_multistart`, on ``workers``
            local processes also when ``scheduler`` is given; resumable).
        rounds: at most this many multi-start passes (stops after one that improves nothing).

    Returns:
        The content of ``study.json``: the numbers of :func:`biped_opt.study.analysis.summarize`
        (``v_wr_rigid``, ``v_wr_soft``, ``v_rs`` [m/s] or None, ``max_walk_saving`` [-],
        ``max_walk_saving_speed`` [m/s], ``rigid_run_speeds``, ``soft_run_speeds`` [m/s],
        ``cases``, ``converged``), ``wall_time_s`` (this run) [s], ``case_wall_time_sum_s`` (sum
        of the cases' solve wall times, over all runs) [s], ``solved_this_run``,
        ``inconsistent_cases`` (converged but ``resim_drift_local`` > :data:`DRIFT_LIMIT`),
        ``figures`` (produced files or the reason each was skipped) and ``settings``;
        ``relaxation_violations`` and ``relaxation_repaired`` (see ``summarize``), and
        ``multistart`` (:func:`~biped_opt.study.multistart.multistart_summary`, with
        ``this_run`` when the pass ran) when any case has been polished.

    Raises:
        ProblemDefinitionError: no cases, cases of several robots, or a folder started with
            other settings.
        SolverError: see :func:`~biped_opt.study.sweep.run_sweep`.
    """
    from biped_opt.study.report import make_figures, write_report
    from biped_opt.study.sweep import failed_cases, finished_cases

    t0 = time.perf_counter()
    settings = settings or StudySettings()
    cases = list(dict.fromkeys(cases))
    if not cases:
        raise ProblemDefinitionError("the study has no cases; give at least one")
    robots = sorted({c.robot for c in cases})
    if len(robots) > 1:
        raise ProblemDefinitionError(f"the cases name several robots {robots}; run one study each")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _check_settings_file(out, settings)
    before = len(finished_cases(out, cases))
    if retry_failed:
        before -= len(failed_cases(out, cases))
    table: Table = run_sweep(
        cases,
        CaseSolver(settings),
        out,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        payload_io=GAIT_PAYLOAD,
        retry_failed=retry_failed,
    )
    ms_run = None
    if multistart:
        from biped_opt.study.multistart import run_multistart

        ms_run = run_multistart(
            cases, CaseSolver(settings), out, rounds=rounds, workers=workers, progress=progress
        )
        table = Table.from_case_files(out, cases)
    records = _records(out, cases)
    study = summarize(table)
    study.update(_multistart_numbers(records, ms_run))
    study["solved_this_run"] = len(cases) - before
    study["case_wall_time_sum_s"] = sum(
        _finite(r.get("wall_time_s")) or 0.0 for r in records.values()
    )
    study["inconsistent_cases"] = sorted(
        cid
        for cid, r in records.items()
        if is_converged(r.get("status"))
        and (_finite(r.get("resim_drift_local")) or 0.0) > DRIFT_LIMIT
    )
    study["unverified_cases"] = sorted(
        cid
        for cid, r in records.items()
        if is_converged(r.get("status")) and _finite(r.get("resim_drift_local")) is None
    )
    study["grid"] = {
        "robot": robots[0],
        "gaits": sorted({c.gait for c in cases}),
        "actuations": sorted({c.actuation for c in cases}),
        "speeds": sorted({c.speed for c in cases}),
        "clearances": sorted({c.clearance for c in cases}),
    }
    study["settings"] = settings.to_dict()
    robot = None
    try:
        robot = load_study_robot(robots[0], settings)
    except Exception as exc:  # noqa: BLE001 - the figures that need the robot say why they skip
        robot_error = f"the robot could not be loaded here: {exc}"
    else:
        robot_error = None
    study["figures"] = make_figures(out, table, records, robot, robot_error)
    study["wall_time_s"] = time.perf_counter() - t0
    study["report"] = write_report(out, study, table, records).name  # relative to the folder
    study["wall_time_s"] = time.perf_counter() - t0
    data = json.dumps(study, indent=1, sort_keys=True, allow_nan=False) + "\n"
    atomic_write_bytes(out / "study.json", data.encode("utf-8"))
    return study
