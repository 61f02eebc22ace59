"""Meshes fine enough for the springs: refine until no mesh-derived bound binds, then check.

The stiffness upper bound of a series-elastic gait is capped so that the fastest spring mode
stays resolved by the collocation mesh (:attr:`GaitOptions.resolution`).  The cap comes from
the mesh, not from the robot: when the optimum sits on it, the reported stiffness and cost are
artefacts of the discretisation.  :func:`solve_resolved` re-solves such a gait on finer meshes,
each warm-started from the last (a failed solve whose stiffness sits on its mesh cap is
re-solved from the default start on the finer mesh: the cap can make a gait infeasible; a
warm-started round that fails is solved again from the default start on its mesh), until

* no stiffness sits on a cap below the physical bound ``GaitOptions.stiffness_bounds[1]``,
* the local re-simulation drift is at most :data:`RESOLVED_DRIFT`, and
* every closed loop stays within :data:`~biped_opt.results.verification.LOOP_GAP_LIMIT` at
  every interval-boundary and collocation state (the loops enter the collocated dynamics at
  the acceleration level: a linkage whose closure is linear in the joint angles, such as
  SoftLegs' parallelogram ankles, stays closed to round-off, a general four-bar only to the
  scheme's stage order, which a higher degree raises),

or the refinement budget is spent (then the result says so).  With
``Refinement(mesh_check=True)`` it goes on refining until the last solve is mesh-independent of
the one on half its intervals at the same degree (CoT within :data:`MESH_COST_TOLERANCE`, every
stiffness within :data:`MESH_STIFFNESS_TOLERANCE`); the standard soft walk needs (96, 32)
intervals at degree 5 for that.  The check, too, raises the degree to :data:`MAX_DEGREE` before
it doubles intervals: at degree 3 the rigid walk's CoT converges at first order (0.2 m/s,
f_h = 0: 0.1238, 0.1260, 0.1275, 0.1285 on 48 to 384 single-support intervals, its straight-knee
arc on the joint limit), at degree 5 (24, 8) and (48, 16) agree to 0.04 % at 0.1281.  Refinement
raises the
collocation degree first (Radau degree 3 -> 5 resolves ``omega h`` up to 3.83 instead of 1.41
at a per-interval error of 1e-3, a 7.4 times higher stiffness cap for 5/3 of the variables),
then doubles the intervals of both phases (4 times the cap for twice the variables).

A series-elastic run doubles its intervals at its degree instead (:class:`RefineOrder`, the
``auto`` order of :func:`refine_order`): at 0.25 m/s, f_h = 0.01 m its default (6, 30) degree-3
solve is optimal at CoT 0.238 with all three stiffnesses on their caps (k = 5.0 / 4.6 / 2.0
N m/rad); at degree 5 on (6, 30) its stiffness-released stage does not converge in 30 minutes,
while on (12, 60) at degree 3, warm-started from it, it is optimal in 180 iterations (3.5
minutes): CoT 0.1853, k = 10.4 / 17.5 N m/rad at the hip and knee inside their caps, the ankle
(8.0) on its cap, drift 2.1e-3, loop gap 1.5e-14 m.  On (24, 120), warm-started from that, no
stiffness binds (k = 10.4 / 16.9 / 8.4 N m/rad, 0.4 / 3.0 / 3.8 % from (12, 60)) and the CoT
is 0.1820, 1.8 % below (12, 60) (acceptable after 1990 iterations, 31 minutes; drift 5.1e-5,
loop gap 4.2e-8 m).  At 0.5 m/s the same rounds end optimal and resolved on (24, 120): CoT
0.2065, 0.1828, 0.1817 on (6, 30), (12, 60), (24, 120), the last two 0.57 % apart with the
same stiffness (48.2 / 19.7 / 14.5 N m/rad).

:func:`mesh_check` re-solves a result on a mesh with twice the intervals and reports the
relative changes of the cost and of the stiffness: a result is mesh-independent when they are
below :data:`MESH_COST_TOLERANCE` and :data:`MESH_STIFFNESS_TOLERANCE`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.builder import GaitOptions
from biped_opt.gaits.solve import GaitRequest, solve_gait
from biped_opt.ocp import SolverOptions, time_budget
from biped_opt.results import GaitResult
from biped_opt.results.verification import LOOP_GAP_LIMIT
from biped_opt.vocabulary import Actuation, Gait, RefineOrder, Status, is_converged

RESOLVED_DRIFT = 1e-3
"""Largest local re-simulation drift of a resolved gait (state units, see verify)."""

MESH_COST_TOLERANCE = 0.01
"""Largest relative change of the cost on a mesh twice as fine [-]."""

MESH_STIFFNESS_TOLERANCE = 0.05
"""Largest relative change of any stiffness on a mesh twice as fine [-]."""

MAX_DEGREE = 5
"""Highest collocation degree the refinement uses before it adds intervals."""

MESH_CHECK_ROUNDS = 4
"""Refinement rounds a mesh-checked solve may take (the standard soft walk: degree 5, then
(48, 16), (96, 32) and (192, 64) intervals)."""


@dataclass(frozen=True)
class Refinement:
    """How far :func:`solve_resolved` may refine.

    Attributes:
        max_rounds: largest number of re-solves after the first solve.
        drift_limit: local re-simulation drift that triggers a refinement.
        mesh_check: also refine until the last solve agrees with the one on half its
            intervals at the same degree within :data:`MESH_COST_TOLERANCE` and
            :data:`MESH_STIFFNESS_TOLERANCE`.
        order: which resolution each round raises first (:class:`RefineOrder`; a string value
            is parsed): ``degree`` (to :data:`MAX_DEGREE`, then twice the intervals),
            ``intervals`` (twice the intervals at the given degree) or ``auto`` (intervals for
            a series-elastic run, degree otherwise: :func:`refine_order`).
    """

    max_rounds: int = 2
    drift_limit: float = RESOLVED_DRIFT
    mesh_check: bool = False
    order: RefineOrder = RefineOrder.AUTO

    def __post_init__(self) -> None:
        object.__setattr__(self, "order", RefineOrder.parse(self.order, "refinement order"))


def capped_stiffness(result: GaitResult, options: GaitOptions) -> list[str]:
    """Stiffness parameters that sit on a cap below the physical upper bound (labels)."""
    bounds = result.active_bounds.stiffness
    top = float(options.stiffness_bounds[1])
    return [
        label
        for label, b in bounds.items()
        if b["active"] == "upper" and b["upper"] < top * (1.0 - 1e-9)
    ]


def _drift(result: GaitResult) -> float:
    """The result's local re-simulation drift (inf when it was not verified)."""
    v = result.verification
    d = None if v is None else v.resim_drift_local
    return float("inf") if d is None else float(d)


def refine_order(order: RefineOrder | str, request: GaitRequest) -> RefineOrder:
    """The order a refinement of ``request`` follows: ``auto`` becomes ``intervals`` for a
    series-elastic run and ``degree`` for every other gait (module docstring: the measured
    cases); ``degree`` and ``intervals`` stay."""
    return case_refine_order(order, request.gait, request.actuation)


def case_refine_order(
    order: RefineOrder | str, gait: Gait | str, actuation: Actuation | str
) -> RefineOrder:
    """:func:`refine_order` of a gait and actuation: ``auto`` becomes ``intervals`` for a
    series-elastic run and ``degree`` otherwise; ``degree`` and ``intervals`` stay."""
    order = RefineOrder.parse(order, "refinement order")
    if order is not RefineOrder.AUTO:
        return order
    soft_run = Gait(gait) is Gait.RUN and Actuation(actuation) is Actuation.SOFT
    return RefineOrder.INTERVALS if soft_run else RefineOrder.DEGREE


def refined_options(
    options: GaitOptions, gait: Gait | str, order: RefineOrder | str = RefineOrder.DEGREE
) -> GaitOptions:
    """The next finer discretisation: with ``order`` ``degree`` the degree up to
    :data:`MAX_DEGREE`, then twice the intervals of every phase; with ``intervals`` twice the
    intervals of every phase at the same degree (``auto`` is resolved by
    :func:`refine_order` first)."""
    order = RefineOrder.parse(order, "refinement order")
    if order is RefineOrder.AUTO:
        raise ProblemDefinitionError(
            "refined_options needs the order 'degree' or 'intervals'; resolve 'auto' with "
            "refine_order(order, request) first"
        )
    if order is RefineOrder.DEGREE and options.degree < MAX_DEGREE:
        return replace(options, degree=MAX_DEGREE)
    return replace(options, intervals=_doubled(options, gait))


def _doubled(options: GaitOptions, gait: Gait | str) -> tuple[int, ...]:
    """Twice the intervals of every phase."""
    return tuple(2 * n for n in options.phase_intervals(gait))


def _loop_gap(result: GaitResult) -> float | None:
    """The result's largest loop-closure gap [m] (None when not measured)."""
    v = result.verification
    return None if v is None or v.loop_gap is None else float(v.loop_gap)


def _round_record(
    result: GaitResult, options: GaitOptions, reasons: list[str], wall: float
) -> dict:
    """One entry of ``meta["mesh_refinement"]`` (``wall``: the round's wall time [s], its
    solves, retries and verification)."""
    return {
        "intervals": list(options.phase_intervals(result.meta["gait"])),
        "degree": int(options.degree),
        "status": result.status,
        "iterations": result.meta.get("iterations"),
        "wall_time_s": float(wall),
        "cot": result.cot,
        "stiffness": result.meta.get("stiffness"),
        "resim_drift_local": _drift(result),
        "loop_gap": _loop_gap(result),
        "refine_because": reasons,
    }


def mesh_changes(coarse: dict, fine: dict) -> tuple[float, float]:
    """(relative CoT change, largest relative stiffness change) from one refinement round's
    record to a finer one's [-] (stiffness change 0 without stiffness)."""
    cot_change = abs(float(fine["cot"]) - float(coarse["cot"])) / abs(float(coarse["cot"]))
    k0, k1 = coarse.get("stiffness") or {}, fine.get("stiffness") or {}
    changes = [abs(float(k1[j]) - float(v)) / abs(float(v)) for j, v in k0.items() if j in k1]
    return float(cot_change), float(max(changes, default=0.0))


def _mesh_reason(history: list[dict]) -> str | None:
    """Why the last round is not yet shown mesh-independent (None: it is; the comparison is
    stored in its record as ``mesh_change``)."""
    last = history[-1]
    prev = history[-2] if len(history) > 1 else None
    halves = prev is not None and [2 * n for n in prev["intervals"]] == list(last["intervals"])
    if not (halves and prev["degree"] == last["degree"] and is_converged(prev["status"])):
        return "mesh independence not checked yet (twice the intervals)"
    cot_change, k_change = mesh_changes(prev, last)
    last["mesh_change"] = {"cot": cot_change, "stiffness": k_change}
    if cot_change < MESH_COST_TOLERANCE and k_change < MESH_STIFFNESS_TOLERANCE:
        return None
    return (
        f"on twice the intervals the CoT changed by {cot_change:.2%}, a stiffness by {k_change:.1%}"
    )


def solve_resolved(
    robot,
    request: GaitRequest,
    options: GaitOptions | None = None,
    solver: SolverOptions | None = None,
    warm_start: GaitResult | None = None,
    refinement: Refinement | None = None,
    on_round: Callable[[GaitResult], None] | None = None,
    resume: GaitResult | None = None,
) -> GaitResult:
    """Solve a gait and refine its mesh until the springs are resolved (module docstring).

    Args:
        robot: a loaded robot.
        request: gait, actuation, speed [m/s], clearance [m].
        options: modelling choices of the first solve (default :class:`GaitOptions`).
        solver: IPOPT options (default the gait default).
        warm_start: an earlier result seeding the first solve; when it was refined, the first
            solve uses its final mesh if that is finer than ``options``'.
        refinement: the refinement budget (default :class:`Refinement`).
        on_round: called with each converged round's result (its ``meta["mesh_refinement"]``
            holding the rounds so far) before the next round starts, e.g. to keep it as a
            checkpoint.
        resume: a result passed to ``on_round`` by an earlier, interrupted call with the same
            arguments: the refinement goes on from its round (its mesh, its rounds so far)
            instead of solving from ``warm_start``, as the interrupted call would have.

    Returns:
        The last result, verified, with ``meta["mesh_refinement"]``: one record per solve
        (intervals, degree, status, iterations, wall time [s] of the round with its retries and
        verification, cot, stiffness, drift, what triggered the next round,
        ``warm_start_failed`` when the round was solved again from the default start) and
        ``meta["resolved"]``: True when the last solve is optimal with no stiffness on a mesh
        cap, a drift within the limit and its loops closed (and, with ``mesh_check``, within
        the tolerances of the solve on half its intervals: ``meta["mesh_independent"]``).
        ``meta["refinement_cut"]`` is True when the time budget
        (:func:`~biped_opt.ocp.time_budget.time_budget`) was spent before a round the last
        one asked for: the refinement is unfinished, not judged.
    """
    refinement = refinement or Refinement()
    order = refine_order(refinement.order, request)
    t0 = time.perf_counter()
    warm_failed = None  # status of this round's warm-started solve when it failed
    if resume is not None:  # the rounds so far are the checkpoint's; its last one is re-judged
        result, history = resume, [dict(r) for r in resume.meta["mesh_refinement"]]
        last = history.pop()
        options = replace(
            options or GaitOptions(),
            degree=int(last["degree"]),
            intervals=tuple(int(n) for n in last["intervals"]),
        )
        t0 -= float(last.get("wall_time_s") or 0.0)  # the round keeps its own wall time
        warm_failed = last.get("warm_start_failed")
    else:
        options = _start_mesh(options or GaitOptions(), warm_start, request.gait)
        result = solve_gait(robot, request, options, solver, warm_start=warm_start, verify=True)
        history = []
    for _ in range(int(refinement.max_rounds) + 1):
        reasons = _refine_reasons(result, options, refinement)
        history.append(_round_record(result, options, reasons, time.perf_counter() - t0))
        if warm_failed is not None:
            history[-1]["warm_start_failed"] = warm_failed
        if not reasons and result.success and refinement.mesh_check:
            why = _mesh_reason(history)
            if why is not None:
                history[-1]["refine_because"] = reasons = [why]
        if not reasons or len(history) > refinement.max_rounds:
            break
        if on_round is not None and result.success:
            result.meta["mesh_refinement"] = [dict(r) for r in history]
            on_round(result)
        if time_budget.remaining() == 0.0:  # the solves of a finer mesh would not start
            result.meta["refinement_cut"] = True
            break
        # the next mesh in the refinement order (also for the mesh check)
        options = refined_options(options, request.gait, order)
        t0 = time.perf_counter()
        seed = result if result.success else None  # after a failure: the default start
        result = solve_gait(robot, request, options, solver, warm_start=seed, verify=True)
        warm_failed = None
        retry = seed is not None and not result.success and time_budget.remaining() != 0.0
        if retry:  # the finer mesh from the default start (a spent budget would not start it)
            warm_failed = str(result.status)
            result = solve_gait(robot, request, options, solver, warm_start=None, verify=True)
    result.meta["mesh_refinement"] = history
    result.meta["refine_order"] = order.value
    resolved = result.status is Status.OPTIMAL and not history[-1]["refine_because"]
    result.meta["resolved"] = bool(resolved)
    if refinement.mesh_check:
        independent = "mesh_change" in history[-1] and not history[-1]["refine_because"]
        result.meta["mesh_independent"] = bool(independent)
    return result


def _start_mesh(options: GaitOptions, warm_start, gait) -> GaitOptions:
    """The finer of the given mesh and the mesh a refined warm start suggests: a neighbouring
    gait that needed a finer mesh most likely needs one too, and starting there saves the rounds
    that would rediscover it.  A warm start that ends with its mesh check (its last round holds
    ``mesh_change``) suggests half the intervals of the mesh it was checked against, at the same
    degree: the check of the new gait then begins one level below where the neighbour's passed,
    so a chain of cases does not climb a level each time a check needs one more round (or a
    round changed branch), while a gait that needs the neighbour's mesh reaches it in one more,
    cheaper, solve."""
    rounds = warm_start.meta.get("mesh_refinement") if isinstance(warm_start, GaitResult) else None
    if not rounds or warm_start.meta.get("gait") != Gait(gait).value:
        return options
    checked = len(rounds) > 1 and "mesh_change" in rounds[-1]
    last = rounds[-2] if checked else rounds[-1]
    n_given = options.phase_intervals(gait)
    n_seed = tuple(int(n) for n in last["intervals"])
    if checked and all(n % 2 == 0 for n in n_seed):
        n_seed = tuple(n // 2 for n in n_seed)
    if int(last["degree"]) < options.degree:
        return options
    intervals = n_seed if sum(n_seed) >= sum(n_given) else tuple(n_given)
    return replace(options, degree=int(last["degree"]), intervals=intervals)


def _refine_reasons(result: GaitResult, options: GaitOptions, refinement: Refinement) -> list[str]:
    """Why a result needs a finer mesh (empty: it does not).  A failed result needs one only
    when a stiffness sits on its mesh cap: springs held that soft by the mesh can make a gait
    infeasible (soft running at low speed on the default mesh)."""
    capped = capped_stiffness(result, options)
    if not result.success:
        return [f"{result.status} with stiffness {label} on the mesh cap" for label in capped]
    reasons = [f"stiffness {label} on the mesh cap" for label in capped]
    if _drift(result) > refinement.drift_limit:
        reasons.append(f"re-simulation drift {_drift(result):.2g} > {refinement.drift_limit:g}")
    gap = _loop_gap(result)
    if gap is not None and gap > LOOP_GAP_LIMIT:
        reasons.append(f"loop gap {gap:.2g} m > {LOOP_GAP_LIMIT:g} m")
    return reasons


def mesh_check(
    robot,
    result: GaitResult,
    options: GaitOptions,
    solver: SolverOptions | None = None,
) -> dict:
    """Re-solve a result on twice the intervals and compare (warm-started from it).

    Args:
        robot: the robot the result was solved for.
        result: a converged result.
        options: the options it was solved with (intervals, degree, ...).
        solver: IPOPT options.

    Returns:
        ``intervals`` and ``degree`` of the finer mesh, its ``status``, ``cot``,
        ``cot_change`` (relative), ``stiffness_change`` (largest relative change over the
        joints, 0 for rigid) and ``independent`` (both within the tolerances, the finer
        solve converged).
    """
    m = result.meta
    gait = Gait(m["gait"])
    fine_options = replace(options, intervals=_doubled(options, gait))
    request = GaitRequest(m["gait"], m["actuation"], m["speed"], m["clearance"])
    fine = solve_gait(robot, request, fine_options, solver, warm_start=result, verify=False)
    cot_change, k_change = mesh_changes(
        {"cot": result.cot, "stiffness": m.get("stiffness")},
        {"cot": fine.cot, "stiffness": fine.meta.get("stiffness")},
    )
    return {
        "intervals": list(fine_options.intervals),
        "degree": int(options.degree),
        "status": fine.status,
        "cot": fine.cot,
        "stiffness": fine.meta.get("stiffness"),
        "cot_change": float(cot_change),
        "stiffness_change": k_change,
        "independent": bool(
            fine.success
            and cot_change < MESH_COST_TOLERANCE
            and k_change < MESH_STIFFNESS_TOLERANCE
        ),
    }
