"""A gait as data: the phases, transitions and periodicity of a half cycle (paper sec. 2.3-2.5).

A :class:`GaitSchedule` says everything that distinguishes one gait from another, and
:func:`biped_opt.gaits.builder.build_gait` turns any schedule into the OCP (7)-(11).  Feet are
named by their role in the half cycle: the reference foot ``robot.feet[0]`` (the "left" foot),
which starts the half cycle in front of the symmetry ``Pi`` of eq. (6), and the other foot
``robot.feet[1]``, which touches down at x = L.

Walking  = single support on the reference foot -> impact of the other foot (flat, at x = L) ->
           double support until T_h.
Running  = flight (the reference foot has just left the ground at x = 0) -> impact of the other
           foot (flat, at x = L) -> single support on the other foot until T_h.

A further gait (a hop, a walk with a toe-off phase) is a new :class:`GaitSchedule` value.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.guess import run_key_postures, walk_key_postures
from biped_opt.gaits.stride import STRIDE_LAW
from biped_opt.vocabulary import Gait, Vocabulary

__all__ = [
    "RUN_SCHEDULE",
    "SCHEDULES",
    "WALK_SCHEDULE",
    "FootPose",
    "FootRole",
    "GaitSchedule",
    "Ground",
    "Invariants",
    "Liftoff",
    "PeriodicitySchedule",
    "PhaseSchedule",
    "Touchdown",
    "Transition",
    "schedule_of",
]


class FootRole(Vocabulary):
    """A foot by its role in the half cycle: ``robot.feet[0]`` or ``robot.feet[1]``."""

    REFERENCE = "reference"
    OTHER = "other"

    def index(self) -> int:
        """Position of the foot in ``robot.feet``."""
        return 0 if self is FootRole.REFERENCE else 1


REFERENCE, OTHER = FootRole.REFERENCE, FootRole.OTHER


@dataclass(frozen=True)
class Ground:
    """Feet kept off the ground along a phase (eq. (11) vi).

    Every point of the feet that can touch the ground stays at least 0 (``clearance=False``)
    or f_h (``clearance=True``) above it.  A clearance row is left out when f_h = 0.

    Attributes:
        name: name of the path constraint.
        feet: the feet it applies to.
        clearance: the lower bound is f_h instead of 0.
        window: normalised phase time window [-]; an entry None takes the value of
            :attr:`GaitOptions.clearance_window`; None: the whole phase.  The window never
            includes the phase ends (see :func:`biped_opt.gaits.constraints.ground_constraint`).
    """

    name: str
    feet: tuple[FootRole, ...]
    clearance: bool = False
    window: tuple[float | None, float | None] | None = None


@dataclass(frozen=True)
class FootPose:
    """A foot's sole frame at ``(x, z, pitch) = (step * L, 0, 0)`` ((x, z) for a point foot).

    Attributes:
        name: name of the boundary constraint.
        foot: which foot.
        step: forward position in step lengths L [-].
        x_only: constrain the forward position x only.
    """

    name: str
    foot: FootRole
    step: float = 0.0
    x_only: bool = False


@dataclass(frozen=True)
class Invariants:
    """The contact and loop-closure invariants of eq. (4b) of a set of feet hold (= 0): the feet
    rest at x = 0 with zero velocity, the loops are closed in position and velocity.  Left out
    when the set has no rows (no feet and no loops).

    Attributes:
        name: name of the boundary constraint.
        feet: the feet in contact (empty: the loop closures alone).
    """

    name: str
    feet: tuple[FootRole, ...] = ()


Boundary = FootPose | Invariants


@dataclass(frozen=True)
class Touchdown:
    """Impact of a foot, eq. (5), (9): the impulse acts on the contacts of the next phase, whose
    normal impulses are >= 0.

    Attributes:
        name: name of the transition and of its guard at the end of the phase before it.
        foot: the foot that touches down.
        step: where it touches down, in step lengths L (flat, on the ground) [-].
    """

    name: str
    foot: FootRole
    step: float = 1.0

    @property
    def guard(self) -> FootPose:
        """The end constraint of the phase before the impact: the foot is on the ground."""
        return FootPose(self.name, self.foot, self.step)


@dataclass(frozen=True)
class Liftoff:
    """A foot leaves the ground: all states are continuous across the transition.

    Attributes:
        name: name of the transition.
    """

    name: str


Transition = Touchdown | Liftoff


@dataclass(frozen=True)
class PhaseSchedule:
    """One phase of a half cycle.

    Attributes:
        name: phase name (also the key of the result's trajectories).
        contacts: feet in contact (the wrench cone and CoP rows of eq. (11) i-iii apply to them).
        stance: the foot the stiffness analysis uses (None in flight).
        ground: feet kept off the ground (eq. (11) vi).
        start, end: boundary constraints at the phase start and end.
        intervals: default number of collocation intervals.
    """

    name: str
    contacts: tuple[FootRole, ...]
    stance: FootRole | None
    intervals: int
    ground: tuple[Ground, ...] = ()
    start: tuple[Boundary, ...] = ()
    end: tuple[Boundary, ...] = ()


@dataclass(frozen=True)
class PeriodicitySchedule:
    """What the periodicity of eq. (10) leaves out.

    Attributes:
        preserved: feet whose invariants (with the loop closures) hold at both ends of the half
            cycle; the projection Z spans the complement of their rows.
        skip_rows: rows of those invariants not implied by the periodicity (those that involve
            the excluded forward position).
        excluded: state indices left out of the periodicity (the forward position).
    """

    preserved: tuple[FootRole, ...] = ()
    skip_rows: tuple[int, ...] = ()
    excluded: tuple[int, ...] = (0,)


KeyPostures = Callable[..., tuple[list[float], list]]
"""``(robot, stride, durations [s]) -> (knot times [s], configurations)`` of the initial guess."""


@dataclass(frozen=True)
class GaitSchedule:
    """A gait as data.

    Attributes:
        name: the gait's name (a :class:`Gait` for walking and running).
        phases: the phases in time order.
        transitions: one per pair of consecutive phases.
        periodicity: what the periodicity constraint leaves out.
        first_phase_fraction: initial guess of the first phase's duration / T_h [-]; the other
            phases share the rest equally.
        stride_law: (alpha, beta) of eq. (14).
        key_postures: the key postures of the initial guess.
    """

    name: Gait | str
    phases: tuple[PhaseSchedule, ...]
    transitions: tuple[Transition, ...]
    periodicity: PeriodicitySchedule
    first_phase_fraction: float
    stride_law: tuple[float, float]
    key_postures: KeyPostures

    def __post_init__(self) -> None:
        if len(self.transitions) != len(self.phases) - 1:
            raise ProblemDefinitionError(
                f"gait schedule {self.name!r}: {len(self.phases)} phases need "
                f"{len(self.phases) - 1} transitions, got {len(self.transitions)}"
            )
        if not 0.0 < self.first_phase_fraction < 1.0:
            raise ProblemDefinitionError(
                f"gait schedule {self.name!r}: first_phase_fraction must lie in (0, 1)"
            )

    @property
    def intervals(self) -> tuple[int, ...]:
        """Default collocation intervals per phase."""
        return tuple(p.intervals for p in self.phases)


_TOUCHDOWN = Touchdown("touchdown", OTHER, 1.0)

WALK_SCHEDULE = GaitSchedule(
    name=Gait.WALK,
    phases=(
        PhaseSchedule(
            "single_support",
            contacts=(REFERENCE,),
            stance=REFERENCE,
            intervals=24,
            ground=(
                Ground("swing_above_ground", (OTHER,)),
                Ground("swing_clearance", (OTHER,), clearance=True, window=(None, None)),
            ),
            start=(Invariants("stance_invariants", (REFERENCE,)),),
            end=(_TOUCHDOWN.guard,),
        ),
        PhaseSchedule("double_support", contacts=(REFERENCE, OTHER), stance=OTHER, intervals=8),
    ),
    transitions=(_TOUCHDOWN,),
    # the stance foot's forward position involves the excluded x
    periodicity=PeriodicitySchedule(preserved=(REFERENCE,), skip_rows=(0,)),
    first_phase_fraction=0.8,
    stride_law=STRIDE_LAW[Gait.WALK],
    key_postures=walk_key_postures,
)
"""Walking: single support on the reference foot, touchdown of the other, double support.

Intervals (24, 8) are fine enough that the resolution cap on k (:attr:`GaitOptions.resolution`)
leaves the SEA springs useful stiffnesses: (16, 6) caps the soft walk's hip at 3.8 N m/rad,
where the motor speed limit leaves no converging solve; (24, 8) caps it at 8.6 N m/rad."""

RUN_SCHEDULE = GaitSchedule(
    name=Gait.RUN,
    phases=(
        PhaseSchedule(
            "flight",
            contacts=(),
            stance=None,
            intervals=6,
            ground=(Ground("feet_above_ground", (REFERENCE, OTHER)),),
            # The flight starts with the loop closures holding at position and velocity level
            # (eq. (4b) of the loops): the dynamics impose them at the acceleration level only.
            start=(
                FootPose("liftoff_position", REFERENCE, 0.0, x_only=True),
                Invariants("loop_invariants"),
            ),
            end=(_TOUCHDOWN.guard,),
        ),
        PhaseSchedule(
            "single_support",
            contacts=(OTHER,),
            stance=OTHER,
            intervals=30,
            ground=(
                Ground("swing_above_ground", (REFERENCE,)),
                Ground("swing_clearance", (REFERENCE,), clearance=True, window=(None, 1.0)),
            ),
        ),
    ),
    transitions=(_TOUCHDOWN,),
    # the loop closures: imposed at the start, kept by the dynamics to the end
    periodicity=PeriodicitySchedule(),
    first_phase_fraction=0.15,
    stride_law=STRIDE_LAW[Gait.RUN],
    key_postures=run_key_postures,
)
"""Running: flight, touchdown of the other foot, single support on it.

Intervals (6, 30) put most intervals in the stance phase, which the optimum makes long (the
flight shrinks to its lower bound at 0.4 m/s): the stiffness cap is computed on the nominal mesh,
and a stance that grows beyond it leaves the spring modes under-resolved ((12, 20): drift
0.013)."""

SCHEDULES: dict[Gait, GaitSchedule] = {Gait.WALK: WALK_SCHEDULE, Gait.RUN: RUN_SCHEDULE}
"""The schedule of each :class:`Gait`."""


def schedule_of(gait: Gait | str | GaitSchedule) -> GaitSchedule:
    """The schedule of a gait (a schedule is returned as is).

    Raises:
        ProblemDefinitionError: ``gait`` names no gait; the message lists the valid ones.
    """
    if isinstance(gait, GaitSchedule):
        return gait
    try:
        return SCHEDULES[Gait(gait)]
    except ValueError:
        valid = ", ".join(g.value for g in Gait)
        raise ProblemDefinitionError(f"unknown gait {gait!r}; valid gaits: {valid}") from None
