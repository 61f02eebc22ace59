"""Walking and running half-cycles as multi-phase optimal control problems (paper sec. 2.3-2.5).

This is the only module that knows what "walk" and "run" mean.  A half cycle starts with the
first foot of ``robot.feet`` (the "left" foot) as the reference foot and ends when the legs have
swapped their roles; the full cycle follows by the symmetry ``Pi`` of eq. (6).

Walking  = single support on the left foot -> impact of the right foot (flat, at x = L) ->
           double support until T_h.
Running  = flight (the left foot has just left the ground at x = 0) -> impact of the right
           foot (flat, at x = L) -> single support on the right foot until T_h.

The cost is eq. (7), ``int ||u||^2 / (m g L) dt`` over the half cycle, the speed and step length
are fixed by the stride law eq. (14) and the switching time t_s is free.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
import pinocchio as pin

from biped_opt.dynamics import (
    ConstrainedDynamics,
    ContactSet,
    ImpactMap,
    Multibody,
    RigidActuation,
    RotorInertia,
    SeriesElasticActuation,
)
from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.stride import GRAVITY, Stride, stride_from_speed
from biped_opt.ocp import (
    BoundaryConstraint,
    DirectCollocation,
    FreeDuration,
    Impact,
    Parameter,
    PathConstraint,
    Periodicity,
    Phase,
    Problem,
    Scheme,
    transcribe,
)
from biped_opt.vocabulary import Actuation, Gait

SX = ca.SX
_END_MARGIN = 1e-6


ActuationKind = Actuation
"""Former name of :class:`biped_opt.vocabulary.Actuation`."""


@dataclass(frozen=True)
class GaitOptions:
    """Modelling choices of a gait problem that are not in the stride.

    Attributes:
        intervals: collocation intervals of (first phase, second phase).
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
            collocation equations but not the dynamics between the points.
        clearance_window: normalised time window of the swing phase in which the swing foot must
            stay at least f_h above the ground (eq. (11) vi) [-].
        min_phase_fraction: smallest fraction of T_h a phase may last [-], in (0, 0.5).  The
            paper gives none; 0.08 is ours (``--min-phase-fraction``).
        first_phase_fraction: initial guess of t_s / T_h [-] (walk, run).
        backend: symbolic multibody backend ("auto", "pinocchio", "builtin").
        rotor_inertia: where a rigid actuator's motor inertia enters (:class:`RotorInertia`;
            default the paper's ``LINK`` model, sec. 2.1).
        velocity_limit: bound on the speed of every joint and motor [rad/s] (m/s for prismatic
            joints), replacing the URDF's ``<limit velocity>``; ``math.inf`` removes it, None
            keeps the URDF's (SoftLegs: 10 rad/s).  The paper bounds joint and motor speeds but
            gives no value (eq. (11) iv-v).
    """

    intervals: tuple[int, int] | None = None
    degree: int = 3
    scheme: Scheme = Scheme.RADAU
    friction: float = 0.8
    stiffness_bounds: tuple[float, float] = (1.0, 500.0)
    stiffness_guess: float = 20.0
    resolution: float | None = 1e-3
    clearance_window: tuple[float, float] = (0.25, 0.75)
    min_phase_fraction: float = 0.08
    first_phase_fraction: dict = field(default_factory=lambda: {Gait.WALK: 0.8, Gait.RUN: 0.15})
    backend: str = "auto"
    rotor_inertia: RotorInertia = RotorInertia.LINK
    velocity_limit: float | None = None

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "rotor_inertia", RotorInertia(self.rotor_inertia))
        except ValueError:
            raise ProblemDefinitionError(
                f"unknown rotor_inertia {self.rotor_inertia!r}; valid: "
                f"{[r.value for r in RotorInertia]}"
            ) from None
        vl = self.velocity_limit
        if vl is not None and not (float(vl) > 0):
            raise ProblemDefinitionError(
                f"velocity_limit must be > 0 [rad/s] (inf: no limit, None: the URDF's); got {vl}"
            )
        f = float(self.min_phase_fraction)
        if not (0.0 < f < 0.5):
            raise ProblemDefinitionError(
                f"min_phase_fraction must lie in (0, 0.5) (a fraction of T_h); got {f}"
            )

    def phase_intervals(self, gait: Gait) -> tuple[int, int]:
        """Intervals of the two phases (defaults: walk (24, 8), run (6, 30)).

        Fine enough that the resolution cap on k (see ``resolution``) leaves the SEA springs
        useful stiffnesses: (16, 6) caps the soft walk's hip at 3.8 N m/rad, where the motor speed
        limit leaves no converging solve; (24, 8) caps it at 8.6 N m/rad.  Running puts most
        intervals in the stance phase, which the optimum makes long (the flight shrinks to its
        lower bound at 0.4 m/s): the cap is computed on the nominal mesh, and a stance that
        grows beyond it leaves the spring modes under-resolved ((12, 20): drift 0.013).
        """
        if self.intervals is not None:
            return self.intervals
        return (24, 8) if gait is Gait.WALK else (6, 30)


@dataclass
class GaitProblem:
    """A transcribed half-cycle gait problem and everything needed to read its solution.

    Attributes:
        robot: the loaded robot.
        stride: speed, clearance, step length and half period.
        actuation: rigid or soft.
        actuation_model: the dynamics' actuation object (state layout).
        problem: the continuous-time :class:`biped_opt.ocp.Problem`.
        nlp: its transcription.
        phases: the two phases in time order.
        contacts: per phase name, the names of the feet in contact.
        stance_foot: per phase name, the foot the stiffness analysis uses (None in flight).
    """

    robot: object
    stride: Stride
    actuation: ActuationKind
    actuation_model: object
    multibody: Multibody
    problem: Problem
    nlp: object
    phases: tuple[Phase, Phase]
    contacts: dict[str, tuple[str, ...]]
    stance_foot: dict[str, str | None]
    options: GaitOptions
    dynamics: dict[str, ConstrainedDynamics]

    @property
    def gait(self) -> Gait:
        """Walking or running."""
        return self.stride.gait

    @property
    def state_permutation(self) -> np.ndarray:
        """Pi on the full state (eq. (6))."""
        return _state_permutation(self.robot, self.actuation_model)


def _state_permutation(robot, act) -> np.ndarray:
    sym = robot.symmetry
    blocks = [sym.permutation_q()]
    if act.is_elastic:
        blocks.append(sym.permutation_actuated())
    blocks.append(sym.permutation_v())
    if act.is_elastic:
        blocks.append(sym.permutation_actuated())
    n = sum(b.shape[0] for b in blocks)
    out = np.zeros((n, n))
    k = 0
    for b in blocks:
        out[k : k + b.shape[0], k : k + b.shape[0]] = b
        k += b.shape[0]
    return out


def _foot_offsets(robot, foot) -> tuple[float, float]:
    """Heel and toe positions along the sole frame's x axis [m] (heel < 0 < toe)."""
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, robot.q_reference())
    sole = data.oMf[model.getFrameId(foot.frame)]
    heel = sole.actInv(data.oMf[model.getFrameId(foot.heel)].translation)
    toe = sole.actInv(data.oMf[model.getFrameId(foot.toe)].translation)
    return float(heel[0]), float(toe[0])


class _Builder:
    """Symbolic pieces shared by the phases of one gait problem."""

    def __init__(self, robot, actuation: ActuationKind, options: GaitOptions) -> None:
        self.robot = robot
        self.options = options
        if actuation is ActuationKind.SOFT:
            self.act = SeriesElasticActuation(robot, tie_symmetric=True)
        else:
            self.act = RigidActuation(robot, rotor_inertia=options.rotor_inertia)
        self.mb = Multibody(self.act.link_model, backend=options.backend)
        self.nx, self.nu, self.np = self.act.nx, self.act.nu, self.act.np
        self.x = SX.sym("x", self.nx)
        self.u = SX.sym("u", self.nu)
        self.p = SX.sym("p", self.np)
        self.feet = {f.name: f for f in robot.feet}
        self.q = self.act.split(self.x).q
        self.v = self.act.split(self.x).v

    # ---------------------------------------------------------------- kinematics
    def frame_z(self, frame: str) -> SX:
        return self.mb.frame_position(frame)(self.q)[2]

    def foot_low_points(self, foot) -> SX:
        """Heights of the frames that can touch the ground [m]."""
        return ca.vertcat(*[self.frame_z(f) for f in foot.contact_frames])

    def contact_set(self, feet: tuple[str, ...]) -> ContactSet:
        return ContactSet(self.robot, self.mb, feet=feet)

    # ---------------------------------------------------------------- constraints
    def wrench_constraint(self, contacts: ContactSet, nz: int) -> PathConstraint | None:
        """Unilateral contact, friction cone and CoP in the sole (eq. (11) i-iii)."""
        z = SX.sym("z", nz)
        rows = []
        mu = self.options.friction
        for name in contacts.foot_names:
            foot = self.feet[name]
            sl = contacts.slices[name]
            w = z[sl]
            fx, fz = w[0], w[1]
            rows += [fz, mu * fz - fx, mu * fz + fx]
            if foot.kind == "flat":
                my = w[2]
                heel, toe = _foot_offsets(self.robot, foot)
                # CoP offset along the sole = -m_y / f_z, within [heel, toe]
                rows += [-my - heel * fz, toe * fz + my]
        if not rows:
            return None
        fn = ca.Function("contact_wrench", [self.x, self.u, z, self.p], [ca.vertcat(*rows)])
        return PathConstraint("contact_wrench", fn, lower=0.0, upper=np.inf)

    def ground_constraint(
        self,
        feet: tuple[str, ...],
        nz: int,
        clearance: float,
        window: tuple[float, float] | None,
        name: str,
    ) -> PathConstraint:
        z = SX.sym("z", nz)
        rows = ca.vertcat(*[self.foot_low_points(self.feet[f]) for f in feet])
        fn = ca.Function(name, [self.x, self.u, z, self.p], [rows])
        # Never at the phase ends: there the guard or the periodicity already puts the foot on
        # the ground, and an inequality active together with those equalities breaks LICQ.
        lo, hi = window if window is not None else (0.0, 1.0)
        window = (max(lo, _END_MARGIN), min(hi, 1.0 - _END_MARGIN))
        return PathConstraint(name, fn, lower=clearance, upper=np.inf, window=window)

    def foot_pose(self, foot: str) -> SX:
        """(x, z, pitch) of a foot's sole frame, or (x, z) for a point foot."""
        cs = self.contact_set((foot,))
        return cs.c(self.q)[cs.slices[foot]]

    def boundary(self, name: str, expr: SX, target) -> BoundaryConstraint:
        fn = ca.Function(name, [self.x, self.p], [expr])
        target = np.asarray(target, dtype=float).reshape(-1)
        return BoundaryConstraint(name, fn, lower=target, upper=target)

    def invariants(self, contacts: ContactSet) -> SX:
        return contacts.invariants(self.q, self.v)

    # ---------------------------------------------------------------- bounds
    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        model = self.robot.model
        qlo = np.array(model.lowerPositionLimit, dtype=float)
        qhi = np.array(model.upperPositionLimit, dtype=float)
        qlo[:3], qhi[:3] = -np.inf, np.inf
        qlo[~np.isfinite(qlo) | (qlo < -1e10)] = -np.inf
        qhi[~np.isfinite(qhi) | (qhi > 1e10)] = np.inf
        vlim = np.array(model.velocityLimit, dtype=float)
        if self.options.velocity_limit is not None:
            vlim[:] = float(self.options.velocity_limit)
        vlim[:3] = np.inf
        vlim[~np.isfinite(vlim) | (vlim <= 0) | (vlim > 1e10)] = np.inf
        parts_lo, parts_hi = [qlo], [qhi]
        idx = self.act.actuated_v_indices if hasattr(self.act, "actuated_v_indices") else None
        idx = np.asarray(self.robot.actuated_v_indices if idx is None else idx)
        if self.act.is_elastic:
            # motor angles are not limited (the paper bounds motor torque and speed only); a soft
            # spring under a gravity load needs deflections of a radian or more
            parts_lo.append(np.full(idx.size, -np.inf))
            parts_hi.append(np.full(idx.size, np.inf))
        parts_lo.append(-vlim)
        parts_hi.append(vlim)
        if self.act.is_elastic:
            parts_lo.append(-vlim[idx])
            parts_hi.append(vlim[idx])
        return np.concatenate(parts_lo), np.concatenate(parts_hi)

    def torque_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lim = np.array([a.torque_limit for a in self.robot.actuators], dtype=float)
        lim[~np.isfinite(lim) | (lim <= 0)] = np.inf
        return -lim, lim


def build_gait(
    robot,
    gait: Gait | str = Gait.WALK,
    actuation: ActuationKind | str = ActuationKind.SOFT,
    speed: float = 0.4,
    clearance: float = 0.01,
    options: GaitOptions | None = None,
) -> GaitProblem:
    """Build and transcribe the half-cycle OCP (7)-(11) of a walking or running gait.

    Args:
        robot: a loaded robot with two feet and a left/right symmetry map.
        gait: ``"walk"`` or ``"run"``.
        actuation: ``"rigid"`` or ``"soft"`` (SEA, stiffness optimised and equal on both legs).
        speed: forward speed v [m/s].
        clearance: minimum swing-foot clearance f_h [m].
        options: modelling choices (intervals, friction, stiffness bounds, ...).

    Returns:
        The :class:`GaitProblem`, transcribed and with its default initial guess set.
    """
    options = options or GaitOptions()
    try:
        actuation = ActuationKind(actuation)
    except ValueError:
        raise ProblemDefinitionError(
            f"unknown actuation {actuation!r}; valid: {[a.value for a in ActuationKind]}"
        ) from None
    if len(robot.feet) != 2:
        raise ProblemDefinitionError(
            f"a biped gait needs exactly two feet; robot {robot.name!r} has {len(robot.feet)}"
        )
    stride = stride_from_speed(gait, speed, clearance, robot.leg_length)
    b = _Builder(robot, actuation, options)
    left, right = robot.feet[0].name, robot.feet[1].name
    T = stride.half_period
    L = stride.step_length
    n1, n2 = options.phase_intervals(stride.gait)
    frac = options.min_phase_fraction
    t1_guess = options.first_phase_fraction[stride.gait] * T
    durations = (
        FreeDuration(frac * T, (1 - frac) * T, t1_guess),
        FreeDuration(frac * T, (1 - frac) * T, T - t1_guess),
    )
    xlo, xhi = b.state_bounds()
    ulo, uhi = b.torque_bounds()
    cost_scale = 1.0 / (robot.mass * GRAVITY * L)
    win = options.clearance_window
    f_h = stride.clearance

    def cost_fn(nz: int) -> ca.Function:
        z = SX.sym("z", nz)
        # ||u||^2 [N^2 m^2]; the factor 1 / (m g L) of eq. (7) is the problem's objective_scale
        return ca.Function("torque_squared", [b.x, b.u, z, b.p], [ca.sumsqr(b.u)])

    def make_phase(name, feet, n, duration, extra_path=(), start=(), end=()):
        cs = b.contact_set(feet)
        dyn = ConstrainedDynamics(b.mb, b.act, cs)
        nz = cs.m
        path = [c for c in (b.wrench_constraint(cs, nz),) if c is not None]
        path += [c(nz) for c in extra_path]
        phase = Phase(
            name=name,
            dynamics=dyn.implicit,
            intervals=n,
            duration=duration,
            x_bounds=(xlo, xhi),
            u_bounds=(ulo, uhi),
            cost=cost_fn(nz),
            path_constraints=path,
            start_constraints=list(start),
            end_constraints=list(end),
        )
        return phase, cs, dyn

    pose_target_right = [L, 0.0, 0.0] if b.feet[right].kind == "flat" else [L, 0.0]
    guard = b.boundary("touchdown", b.foot_pose(right), pose_target_right)

    if stride.gait is Gait.WALK:
        start_cs = b.contact_set((left,))
        left_target = [0.0, 0.0, 0.0] if b.feet[left].kind == "flat" else [0.0, 0.0]
        n_left = len(left_target)
        inv = b.invariants(start_cs)
        start_target = np.zeros(inv.shape[0])
        start_target[:n_left] = left_target
        start = [b.boundary("stance_invariants", inv, start_target)]
        swing = (lambda nz: b.ground_constraint((right,), nz, 0.0, None, "swing_above_ground"),)
        if f_h > 0:
            swing += (lambda nz: b.ground_constraint((right,), nz, f_h, win, "swing_clearance"),)
        ph1, cs1, dyn1 = make_phase(
            "single_support", (left,), n1, durations[0], swing, start=start, end=[guard]
        )
        ph2, cs2, dyn2 = make_phase("double_support", (left, right), n2, durations[1])
        contacts = {ph1.name: (left,), ph2.name: (left, right)}
        stance = {ph1.name: left, ph2.name: right}
        preserved = start_cs
        preserved_skip = (0,)  # the stance foot's forward position involves the excluded x
    else:
        # The flight starts with the loop closures holding at position and velocity level
        # (eq. (4b) of the loops): the dynamics impose them at the acceleration level only.
        loops = b.contact_set(())
        start = [b.boundary("liftoff_position", b.foot_pose(left)[0], [0.0])]
        if loops.m:
            inv = b.invariants(loops)
            start.append(b.boundary("loop_invariants", inv, np.zeros(inv.shape[0])))
        airborne = (
            lambda nz: b.ground_constraint((left, right), nz, 0.0, None, "feet_above_ground"),
        )
        ph1, cs1, dyn1 = make_phase(
            "flight", (), n1, durations[0], airborne, start=start, end=[guard]
        )
        swing = (lambda nz: b.ground_constraint((left,), nz, 0.0, None, "swing_above_ground"),)
        if f_h > 0:
            swing += (
                lambda nz: b.ground_constraint((left,), nz, f_h, (win[0], 1.0), "swing_clearance"),
            )
        ph2, cs2, dyn2 = make_phase("single_support", (right,), n2, durations[1], swing)
        contacts = {ph1.name: (), ph2.name: (right,)}
        stance = {ph1.name: None, ph2.name: right}
        preserved = loops  # imposed at the start, kept by the dynamics to the end
        preserved_skip = ()

    impact_cs = cs2
    impact = ImpactMap(b.mb, b.act, impact_cs)
    lam_lo = np.full(impact_cs.m, -np.inf)
    for name in impact_cs.foot_names:
        lam_lo[impact_cs.slices[name].start + 1] = 0.0  # normal impulse >= 0
    transition = Impact(
        ph1,
        ph2,
        impact.implicit,
        impact_cs.m,
        impulse_bounds=(lam_lo, np.inf),
        impulse_guess=0.0,
        name="touchdown",
    )

    parameters = []
    if b.act.is_elastic:
        klo, khi = options.stiffness_bounds
        khi = np.full(b.np, float(khi))
        if options.resolution is not None:
            khi = np.minimum(
                khi,
                _resolved_stiffness(
                    robot,
                    b.act,
                    DirectCollocation(options.degree, options.scheme).resolved_step(
                        options.resolution
                    ),
                    max(t1_guess / n1, (T - t1_guess) / n2),
                ),
            )
        klo = np.minimum(np.full(b.np, float(klo)), 0.5 * khi)
        parameters.append(
            Parameter(
                "stiffness",
                b.np,
                lower=klo,
                upper=khi,
                guess=np.clip(options.stiffness_guess, klo, khi),
            )
        )
    Pi = _state_permutation(robot, b.act)
    problem = Problem(
        phases=[ph1, ph2],
        transitions=[transition],
        parameters=parameters,
        periodicity=Periodicity(permutation=Pi, excluded=(0,)),
        total_duration=T,
        objective_scale=cost_scale,
    )
    gp = GaitProblem(
        robot=robot,
        stride=stride,
        actuation=actuation,
        actuation_model=b.act,
        multibody=b.mb,
        problem=problem,
        nlp=None,
        phases=(ph1, ph2),
        contacts=contacts,
        stance_foot=stance,
        options=options,
        dynamics={ph1.name: dyn1, ph2.name: dyn2},
    )
    from biped_opt.gaits.guess import default_guess  # guess needs the built phases

    guess = default_guess(gp)
    # Periodicity projection Z of eq. (10): directions not implied by the invariants that hold
    # at both ends of the half cycle (stance foot through walking, loop closures always).
    # Any Z whose columns complement the invariants' row space gives the same feasible set (the
    # invariants hold at both ends), so Z is computed at a posture that does not depend on the
    # stride (then the NLP graph does not either and solvers are shared across speeds); the
    # guess's initial state is the fallback when the invariants are singular there.
    try:
        Z = _periodicity_projection(b, preserved, preserved_skip, _projection_state(b), Pi)
    except ProblemDefinitionError:
        Z = _periodicity_projection(b, preserved, preserved_skip, guess.initial_state_of(gp), Pi)
    problem.periodicity = Periodicity(permutation=Pi, excluded=(0,), projection=Z)
    gp.nlp = transcribe(problem, DirectCollocation(degree=options.degree, scheme=options.scheme))
    guess.apply(gp)
    return gp


def spring_mode_frequency(robot, k_joint, q: np.ndarray | None = None) -> float:
    """Highest natural frequency of the series-elastic robot, linearised about rest [rad/s].

    The undamped, gravity-free linearisation of eq. (3) about the posture ``q`` (default: the
    reference posture) with the floating base free and only the loop closures imposed:
    ``omega^2`` are the generalised eigenvalues of the spring stiffness
    ``[S^T K S, -S^T K; -K S, K]`` against the mass ``diag(M(q), I_m)`` on the null space of the
    loop Jacobian.  Contacts only remove degrees of freedom, so by eigenvalue interlacing this
    flight value bounds the frequency of every contact phase from above.

    Args:
        robot: a loaded robot with actuator motor inertias.
        k_joint: stiffness of every actuated joint, in ``robot.actuated_joints`` order [N m/rad].
        q: configuration [m, rad] (default ``robot.q_reference()``).

    Returns:
        The largest omega [rad/s].
    """
    import scipy.linalg as sla

    from biped_opt.model.planar import loop_jacobian

    model = robot.model
    data = model.createData()
    q = robot.q_reference() if q is None else np.asarray(q, dtype=float)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    nv = model.nv
    act_v = np.asarray(robot.actuated_v_indices, dtype=int)
    na = act_v.size
    k = np.asarray(k_joint, dtype=float).reshape(-1)
    if k.size != na:
        raise ProblemDefinitionError(f"k_joint has {k.size} entries; the robot has {na} actuators")
    S = np.zeros((na, nv))
    S[np.arange(na), act_v] = 1.0
    I_m = np.array([a.motor_inertia for a in robot.actuators], dtype=float)
    if np.any(I_m <= 0):
        raise ProblemDefinitionError("spring modes need a positive motor inertia on every actuator")
    K = np.diag(k)
    stiffness = np.block([[S.T @ K @ S, -S.T @ K], [-K @ S, K]])
    mass = sla.block_diag(M, np.diag(I_m))
    J = loop_jacobian(robot, q) if robot.loops else np.zeros((0, nv))
    N = sla.null_space(np.hstack([J, np.zeros((J.shape[0], na))]))
    w2 = sla.eigh(N.T @ stiffness @ N, N.T @ mass @ N, eigvals_only=True)
    return float(np.sqrt(max(float(w2.max()), 0.0)))


def _resolved_stiffness(robot, act, step: float, h: float) -> np.ndarray:
    """Largest stiffness per parameter that keeps the spring modes resolved [N m/rad].

    ``omega_max(k) h <= step`` on an interval of length h [s], omega_max from
    :func:`spring_mode_frequency`.  omega_max^2 grows monotonically with every k (the spring
    energy is a sum of non-negative terms), so bounding the box corner bounds the whole box.  The
    corner's shape is set per parameter by the frequency of that parameter's springs alone, and
    the corner is then scaled so that the modes of all springs together sit at the limit
    (omega^2 is homogeneous of degree one in k).
    """
    P = np.asarray(act.parameter_map, dtype=float)
    target = (step / h) ** 2
    shape = np.empty(P.shape[1])
    for i in range(P.shape[1]):
        shape[i] = target / spring_mode_frequency(robot, P[:, i]) ** 2
    return shape * target / spring_mode_frequency(robot, P @ shape) ** 2


def _projection_state(b: _Builder) -> np.ndarray:
    """The robot's reference posture at rest (springs undeflected), as a state [m, rad, m/s,
    rad/s]: it does not depend on speed or clearance, so neither does the NLP's graph."""
    q = ca.DM(np.asarray(b.robot.q_reference(), dtype=float))
    v = ca.DM.zeros(b.robot.model.nv)
    if b.act.is_elastic:
        x = b.act.join(q, v, b.act.chi(q), ca.DM.zeros(b.act.na))
    else:
        x = b.act.join(q, v)
    return np.asarray(ca.DM(x), dtype=float).reshape(-1)


def _periodicity_projection(
    b: _Builder, preserved: ContactSet, skip_rows, x0: np.ndarray, Pi: np.ndarray
) -> np.ndarray:
    """Null-space basis Z of the invariants' Jacobian w.r.t. the periodic states (eq. (10)).

    The rows of invariants that depend on the excluded forward position (the stance foot's x)
    are not implied by the periodicity and are kept out of the Jacobian.
    """
    inv = b.invariants(preserved)
    keep = [i for i in range(inv.shape[0]) if i not in skip_rows]
    if not keep:
        return np.eye(b.nx - 1)
    jac = ca.Function("dinv", [b.x], [ca.jacobian(inv[keep], b.x)])
    A = np.array(jac(x0))
    A = np.delete(A, 0, axis=1)
    _, s, vt = np.linalg.svd(A)
    rank = int(np.sum(s > 1e-9 * max(1.0, s[0])))
    if rank != len(keep):
        raise ProblemDefinitionError(
            f"the invariants that hold through the half cycle are dependent at the initial "
            f"state (rank {rank} < {len(keep)}): the robot is in a singular configuration"
        )
    return vt[rank:].T


def with_options(gp: GaitProblem, **changes) -> GaitOptions:
    """A copy of the problem's options with some fields changed."""
    return replace(gp.options, **changes)
