"""Modelling choices of a gait problem that are not in the stride (:class:`GaitOptions`)."""

from __future__ import annotations

from dataclasses import dataclass

from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.schedule import GaitSchedule, schedule_of
from biped_opt.ocp import Scheme
from biped_opt.vocabulary import Backend, Gait, RotorInertia

__all__ = ["GaitOptions"]


@dataclass(frozen=True)
class GaitOptions:
    """Modelling choices of a gait problem that are not in the stride.

    Attributes:
        intervals: collocation intervals per phase (None: the schedule's,
            :attr:`GaitSchedule.intervals`).
        degree: collocation polynomial degree c.
        scheme: collocation points (Radau or Legendre).
        friction: static friction coefficient mu of the ground [-].
        stiffness_bounds: bounds of the SEA stiffness k [N m/rad].
        stiffness_guess: initial guess of k [N m/rad].
        resolution: largest relative error per collocation interval allowed for the fastest
            spring mode of the series-elastic robot, ``|R(i omega h) - exp(i omega h)|`` with R the
            scheme's stability function [-]; it caps the stiffness bounds so that omega_max h stays
            below :meth:`DirectCollocation.resolved_step` (None: no cap).  Unresolved spring modes
            let the optimiser exploit the discretisation error: the solution then satisfies the
            collocation equations but not the dynamics between the points.  The paper states
            no such bound; 1e-3 is ours (``--spring-resolution``).  A looser value raises the
            caps (1e-2: 2.4 times at degree 3) and leaves the judgement to the re-simulation
            and the mesh check.
        clearance_window: normalised time window of the swing phase in which the swing foot must
            stay at least f_h above the ground (eq. (11) vi) [-].
        min_phase_fraction: smallest fraction of T_h a phase may last [-], in (0, 0.5).  The
            paper gives none; 0.08 is ours (``--min-phase-fraction``).
        first_phase_fraction: initial guess of t_s / T_h [-]: a number, a dict per gait
            (``{Gait.WALK: 0.8}``; gaits it does not name keep their schedule's) or None (the
            schedule's :attr:`GaitSchedule.first_phase_fraction`: walk 0.8, run 0.15).
        backend: symbolic multibody backend (:class:`~biped_opt.vocabulary.Backend`).
        rotor_inertia: where a rigid actuator's motor inertia enters (:class:`RotorInertia`;
            default the paper's ``LINK`` model, sec. 2.1).
        velocity_limit: bound on the speed of every joint and motor [rad/s] (m/s for prismatic
            joints), replacing the URDF's ``<limit velocity>``; ``math.inf`` removes it, None
            keeps the URDF's (SoftLegs: 10 rad/s).  The paper bounds joint and motor speeds but
            gives no value (eq. (11) iv-v).
        foot_length_scale: factor on the heel and toe offsets of every flat foot from its sole
            frame [-], > 0: the range of the centre of pressure (eq. (11) iii) and the points
            the clearance (eq. (11) vi) keeps above the ground scale with it; the foot's mass,
            inertia and sole frame stay the URDF's.  The paper gives the foot's size only
            through its CAD model; 1 keeps the URDF's heel and toe.
    """

    intervals: tuple[int, ...] | None = None
    degree: int = 3
    scheme: Scheme = Scheme.RADAU
    friction: float = 0.8
    stiffness_bounds: tuple[float, float] = (1.0, 500.0)
    stiffness_guess: float = 20.0
    resolution: float | None = 1e-3
    clearance_window: tuple[float, float] = (0.25, 0.75)
    min_phase_fraction: float = 0.08
    first_phase_fraction: float | dict | None = None
    backend: Backend | str = Backend.AUTO
    rotor_inertia: RotorInertia = RotorInertia.LINK
    velocity_limit: float | None = None
    foot_length_scale: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "rotor_inertia", RotorInertia.parse(self.rotor_inertia, "rotor_inertia")
        )
        vl = self.velocity_limit
        if vl is not None and not (float(vl) > 0):
            raise ProblemDefinitionError(
                f"velocity_limit must be > 0 [rad/s] (inf: no limit, None: the URDF's); got {vl}"
            )
        s = float(self.foot_length_scale)
        if not (0.0 < s < float("inf")):
            raise ProblemDefinitionError(
                f"foot_length_scale must be a finite number > 0 (1: the URDF's foot); got {s}"
            )
        f = float(self.min_phase_fraction)
        if not (0.0 < f < 0.5):
            raise ProblemDefinitionError(
                f"min_phase_fraction must lie in (0, 0.5) (a fraction of T_h); got {f}"
            )
        r = self.resolution
        if r is not None and not (0.0 < float(r) < 1.0):
            raise ProblemDefinitionError(
                f"resolution must lie in (0, 1) (a relative error per interval; None: no "
                f"stiffness cap); got {r}"
            )

    def phase_intervals(self, gait: Gait | str | GaitSchedule) -> tuple[int, ...]:
        """Intervals of the phases: ``intervals``, or the schedule's defaults (walk (24, 8),
        run (6, 30); see :data:`~biped_opt.gaits.schedule.WALK_SCHEDULE`)."""
        if self.intervals is not None:
            return self.intervals
        return schedule_of(gait).intervals

    def first_fraction(self, gait: Gait | str | GaitSchedule) -> float:
        """Initial guess of the first phase's duration / T_h of a gait [-]."""
        schedule = schedule_of(gait)
        given = self.first_phase_fraction
        if isinstance(given, dict):
            given = given.get(schedule.name)
        return schedule.first_phase_fraction if given is None else float(given)
