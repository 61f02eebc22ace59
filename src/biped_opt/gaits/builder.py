"""A gait schedule as a multi-phase optimal control problem (paper sec. 2.3-2.5).

:func:`build_gait` turns a :class:`~biped_opt.gaits.schedule.GaitSchedule` (walking and running
are :data:`~biped_opt.gaits.schedule.WALK_SCHEDULE` and
:data:`~biped_opt.gaits.schedule.RUN_SCHEDULE`) into the half-cycle OCP (7)-(11) and transcribes
it.  A half cycle starts with the first foot of ``robot.feet`` (the "left" foot) as the
reference foot and ends when the legs have swapped their roles; the full cycle follows by the
symmetry ``Pi`` of eq. (6).

The cost is eq. (7), ``int ||u||^2 / (m g L) dt`` over the half cycle, the speed and step length
are fixed by the stride law eq. (14) and the switching times are free.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from biped_opt.dynamics import ConstrainedDynamics, ContactSet, ImpactMap, Multibody
from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.constraints import GaitSymbols
from biped_opt.gaits.guess import GaitGuess, default_guess
from biped_opt.gaits.options import GaitOptions
from biped_opt.gaits.periodicity import (
    periodicity_projection,
    projection_state,
    state_permutation,
)
from biped_opt.gaits.resolution import spring_mode_frequency, stiffness_parameter
from biped_opt.gaits.schedule import (
    Boundary,
    FootPose,
    FootRole,
    GaitSchedule,
    Ground,
    Liftoff,
    PhaseSchedule,
    Touchdown,
    schedule_of,
)
from biped_opt.gaits.stride import GRAVITY, Stride, stride_from_law
from biped_opt.ocp import (
    BoundaryConstraint,
    Continuity,
    DirectCollocation,
    FreeDuration,
    Impact,
    PathConstraint,
    Periodicity,
    Phase,
    Problem,
    transcribe,
)
from biped_opt.vocabulary import Actuation, FootKind, Gait

__all__ = [
    "ActuationKind",
    "GaitOptions",
    "GaitProblem",
    "build_gait",
    "spring_mode_frequency",
    "with_options",
]

ActuationKind = Actuation
"""Former name of :class:`biped_opt.vocabulary.Actuation`."""


@dataclass
class GaitProblem:
    """A transcribed half-cycle gait problem and everything needed to read its solution.

    Attributes:
        robot: the loaded robot.
        stride: speed, clearance, step length and half period.
        actuation: rigid or soft.
        actuation_model: the dynamics' actuation object (state layout).
        multibody: the symbolic multibody model of the links.
        problem: the continuous-time :class:`biped_opt.ocp.Problem`.
        nlp: its transcription.
        phases: the phases in time order.
        contacts: per phase name, the names of the feet in contact.
        stance_foot: per phase name, the foot the stiffness analysis uses (None in flight).
        options: the modelling choices.
        dynamics: per phase name, its constrained dynamics.
        schedule: the gait schedule the problem was built from.
        build_time_s: wall time of :func:`build_gait` (symbols, transcription, guess) [s].
    """

    robot: object
    stride: Stride
    actuation: Actuation
    actuation_model: object
    multibody: Multibody
    problem: Problem
    nlp: object
    phases: tuple[Phase, ...]
    contacts: dict[str, tuple[str, ...]]
    stance_foot: dict[str, str | None]
    options: GaitOptions
    dynamics: dict[str, ConstrainedDynamics]
    schedule: GaitSchedule
    build_time_s: float = float("nan")

    @property
    def gait(self) -> Gait | str:
        """Walking or running (the schedule's name)."""
        return self.stride.gait

    @property
    def state_permutation(self) -> np.ndarray:
        """Pi on the full state (eq. (6))."""
        return state_permutation(self.robot, self.actuation_model)


def build_gait(
    robot,
    gait: Gait | str | GaitSchedule = Gait.WALK,
    actuation: Actuation | str = Actuation.SOFT,
    speed: float = 0.4,
    clearance: float = 0.01,
    options: GaitOptions | None = None,
) -> GaitProblem:
    """Build and transcribe the half-cycle OCP (7)-(11) of a gait.

    Args:
        robot: a loaded robot with two feet and a left/right symmetry map.
        gait: ``"walk"``, ``"run"`` or a :class:`GaitSchedule`.
        actuation: ``"rigid"`` or ``"soft"`` (SEA, stiffness optimised and equal on both legs).
        speed: forward speed v [m/s].
        clearance: minimum swing-foot clearance f_h [m].
        options: modelling choices (intervals, friction, stiffness bounds, ...).

    Returns:
        The :class:`GaitProblem`, transcribed and with its default initial guess set.
    """
    t_start = time.perf_counter()
    options = options or GaitOptions()
    actuation = Actuation.parse(actuation, "actuation")
    if len(robot.feet) != 2:
        raise ProblemDefinitionError(
            f"a biped gait needs exactly two feet; robot {robot.name!r} has {len(robot.feet)}"
        )
    schedule = schedule_of(gait)
    stride = stride_from_law(schedule.name, schedule.stride_law, speed, clearance, robot.leg_length)
    intervals = tuple(options.phase_intervals(schedule))
    if len(intervals) != len(schedule.phases):
        raise ProblemDefinitionError(
            f"intervals {intervals} give {len(intervals)} phases; the {schedule.name} gait has "
            f"{len(schedule.phases)}"
        )
    b = GaitSymbols(robot, actuation, options)
    durations = _duration_guesses(schedule, stride, options)
    built = [
        _phase(b, spec, stride, n, _free_duration(d, stride, options))
        for spec, n, d in zip(schedule.phases, intervals, durations, strict=True)
    ]
    problem = _problem(b, schedule, stride, built, durations, intervals)
    gp = GaitProblem(
        robot=robot,
        stride=stride,
        actuation=actuation,
        actuation_model=b.act,
        multibody=b.mb,
        problem=problem,
        nlp=None,
        phases=tuple(ph for ph, _, _ in built),
        contacts={spec.name: _names(b, spec.contacts) for spec in schedule.phases},
        stance_foot={spec.name: _stance(b, spec) for spec in schedule.phases},
        options=options,
        dynamics={ph.name: dyn for ph, _, dyn in built},
        schedule=schedule,
    )
    guess = default_guess(gp)
    periodicity = problem.periodicity
    problem.periodicity = replace(periodicity, projection=_projection(b, gp, guess))
    gp.nlp = transcribe(problem, DirectCollocation(degree=options.degree, scheme=options.scheme))
    guess.apply(gp)
    gp.build_time_s = time.perf_counter() - t_start
    return gp


def with_options(gp: GaitProblem, **changes) -> GaitOptions:
    """A copy of the problem's options with some fields changed."""
    return replace(gp.options, **changes)


# ---------------------------------------------------------------------- pieces of a schedule
def _name(b: GaitSymbols, role: FootRole) -> str:
    return b.robot.feet[FootRole(role).index()].name


def _names(b: GaitSymbols, roles: tuple[FootRole, ...]) -> tuple[str, ...]:
    return tuple(_name(b, r) for r in roles)


def _stance(b: GaitSymbols, spec: PhaseSchedule) -> str | None:
    return None if spec.stance is None else _name(b, spec.stance)


def _problem(b: GaitSymbols, schedule: GaitSchedule, stride: Stride, built, durations, intervals):
    """The OCP of the built phases: impacts or continuity between them, the stiffness parameter
    of a soft robot, the periodicity (its projection is set once the guess is known) and the
    cost scale 1 / (m g L) of eq. (7)."""
    phases = [ph for ph, _, _ in built]
    transitions = [
        Continuity(phases[i], phases[i + 1], name=tr.name)
        if isinstance(tr, Liftoff)
        else _impact(b, tr, schedule.phases[i + 1], phases[i], phases[i + 1], built[i + 1][1])
        for i, tr in enumerate(schedule.transitions)
    ]
    parameters = []
    if b.act.is_elastic:
        parameters.append(stiffness_parameter(b.robot, b.act, b.options, durations, intervals))
    Pi = state_permutation(b.robot, b.act)
    return Problem(
        phases=phases,
        transitions=transitions,
        parameters=parameters,
        periodicity=Periodicity(permutation=Pi, excluded=schedule.periodicity.excluded),
        total_duration=stride.half_period,
        objective_scale=1.0 / (b.robot.mass * GRAVITY * stride.step_length),
    )


def _duration_guesses(schedule: GaitSchedule, stride: Stride, options: GaitOptions):
    """Guessed phase durations [s]: the first phase's fraction of T_h, the rest shared."""
    T = stride.half_period
    t1 = options.first_fraction(schedule) * T
    rest = len(schedule.phases) - 1
    return (t1,) + ((T - t1) / rest,) * rest


def _free_duration(guess: float, stride: Stride, options: GaitOptions) -> FreeDuration:
    """A phase duration free within [f, 1 - f] T_h, f = ``options.min_phase_fraction``."""
    T, frac = stride.half_period, options.min_phase_fraction
    return FreeDuration(frac * T, (1 - frac) * T, guess)


def _phase(b: GaitSymbols, spec: PhaseSchedule, stride: Stride, n: int, duration: FreeDuration):
    """(Phase, its ContactSet, its ConstrainedDynamics) of one scheduled phase."""
    cs = b.contact_set(_names(b, spec.contacts))
    dyn = ConstrainedDynamics(b.mb, b.act, cs)
    nz = cs.m
    path = [b.wrench_constraint(cs, nz)] + [_ground(b, g, nz, stride) for g in spec.ground]
    phase = Phase(
        name=spec.name,
        dynamics=dyn.implicit,
        intervals=n,
        duration=duration,
        x_bounds=b.state_bounds(),
        u_bounds=b.torque_bounds(),
        cost=b.cost(nz),
        path_constraints=[c for c in path if c is not None],
        start_constraints=_boundaries(b, spec.start, stride),
        end_constraints=_boundaries(b, spec.end, stride),
    )
    return phase, cs, dyn


def _ground(b: GaitSymbols, spec: Ground, nz: int, stride: Stride) -> PathConstraint | None:
    """The ground or clearance rows of eq. (11) vi; None for a clearance row when f_h = 0."""
    if spec.clearance and not stride.clearance > 0:
        return None
    window = spec.window
    if window is not None:
        default = b.options.clearance_window
        window = tuple(d if w is None else w for w, d in zip(window, default, strict=True))
    height = stride.clearance if spec.clearance else 0.0
    return b.ground_constraint(_names(b, spec.feet), nz, height, window, spec.name)


def _boundaries(b: GaitSymbols, specs: tuple[Boundary, ...], stride: Stride):
    out = [_boundary(b, spec, stride) for spec in specs]
    return [c for c in out if c is not None]


def _boundary(b: GaitSymbols, spec: Boundary, stride: Stride) -> BoundaryConstraint | None:
    """A foot pose at ``step * L`` on the ground, or invariants = 0 (None without rows)."""
    if isinstance(spec, FootPose):
        foot = _name(b, spec.foot)
        pose = b.foot_pose(foot)
        x = spec.step * stride.step_length
        if spec.x_only:
            return b.boundary(spec.name, pose[0], [x])
        target = [x, 0.0, 0.0] if b.feet[foot].kind == FootKind.FLAT else [x, 0.0]
        return b.boundary(spec.name, pose, target)
    cs = b.contact_set(_names(b, spec.feet))
    if not cs.m:
        return None
    inv = b.invariants(cs)
    return b.boundary(spec.name, inv, np.zeros(inv.shape[0]))


def _impact(
    b: GaitSymbols,
    spec: Touchdown,
    after_spec: PhaseSchedule,
    before: Phase,
    after: Phase,
    contacts: ContactSet,
) -> Impact:
    """Impact on the contacts of the phase after it (eq. (5), (9)), normal impulses >= 0."""
    if spec.foot not in after_spec.contacts:
        raise ProblemDefinitionError(
            f"touchdown {spec.name!r}: the {spec.foot} foot is not in contact in the phase "
            f"{after_spec.name!r} after it"
        )
    impact = ImpactMap(b.mb, b.act, contacts)
    lam_lo = np.full(contacts.m, -np.inf)
    for name in contacts.foot_names:
        lam_lo[contacts.slices[name].start + 1] = 0.0  # normal impulse >= 0
    return Impact(
        before,
        after,
        impact.implicit,
        contacts.m,
        impulse_bounds=(lam_lo, np.inf),
        impulse_guess=0.0,
        name=spec.name,
    )


def _projection(b: GaitSymbols, gp: GaitProblem, guess: GaitGuess) -> np.ndarray:
    """Periodicity projection Z of eq. (10) at the reference posture at rest; the guess's
    initial state is the fallback when the invariants are singular there."""
    spec = gp.schedule.periodicity
    preserved = b.contact_set(_names(b, spec.preserved))
    try:
        x0 = projection_state(b)
        return periodicity_projection(b, preserved, spec.skip_rows, x0, spec.excluded)
    except ProblemDefinitionError:
        x0 = guess.initial_state_of(gp)
        return periodicity_projection(b, preserved, spec.skip_rows, x0, spec.excluded)
