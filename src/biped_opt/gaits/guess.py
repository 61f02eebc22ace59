"""Initial guesses of a gait: key postures by inverse kinematics, linearly interpolated, and the
lift of a solved gait across actuations.

The key postures come from the gait's schedule (:attr:`GaitSchedule.key_postures`).
Walking (:func:`walk_key_postures`): the double-support posture at the end of the half cycle
(left foot at x = 0, right foot at x = L), its mirror image shifted back by L at t = 0, and a
mid-swing posture with the right foot above the left one.  Running (:func:`run_key_postures`):
the left foot at lift-off at t = 0 with the right foot in the air ahead of it, the right foot at
touchdown (x = L) with the left foot in the air, and the mirror image of the first posture
shifted forward by L at T_h.
Velocities are the time derivatives of the interpolation; motors start undeflected; the stance
foot carries the weight.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from biped_opt.dynamics import RigidActuation, SeriesElasticActuation
from biped_opt.dynamics.state_layout import StateLayout
from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.postures import FootTarget, interpolate_postures, solve_posture
from biped_opt.gaits.stride import GRAVITY, Stride
from biped_opt.ocp import Block, DirectCollocation, Scheme
from biped_opt.ocp.collocation import _lagrange_derivative
from biped_opt.vocabulary import Actuation

SWING_LIFT = 0.02
"""Height of the swing foot above the clearance f_h in the key postures [m]."""

RUN_AHEAD = 0.3
"""Forward position of the swing foot at lift-off in the running guess, in step lengths [-]."""


@dataclass
class GaitGuess:
    """Piecewise-linear configuration guess over the phases of a half cycle.

    Attributes:
        durations: guessed phase durations [s] (the first is the switching time t_s of a
            two-phase gait).
        half_period: T_h [s].
        knot_times: absolute times of the key postures [s].
        postures: the key configurations (nq each).
    """

    durations: tuple[float, ...]
    half_period: float
    knot_times: list[float]
    postures: list[np.ndarray]

    @property
    def switch_time(self) -> float:
        """Guessed end of the first phase t_s [s]."""
        return self.durations[0]

    def q(self, t: float) -> np.ndarray:
        """Configuration at absolute time t [s]."""
        return interpolate_postures(self.knot_times, self.postures, np.array([t]))[0]

    def v(self, t: float) -> np.ndarray:
        """Velocity at absolute time t [s] (slope of the interpolation, centred)."""
        dt = 1e-4 * self.half_period
        a, b = max(t - dt, 0.0), min(t + dt, self.half_period)
        return (self.q(b) - self.q(a)) / (b - a)

    def state(self, gp, t: float) -> np.ndarray:
        """Full state of the actuation model at absolute time t [s]."""
        q, v = self.q(t), self.v(t)
        act = gp.actuation_model
        idx = np.asarray(gp.robot.actuated_v_indices)
        if act.is_elastic:
            return np.concatenate([q, q[idx], v, v[idx]])
        return np.concatenate([q, v])

    @property
    def initial_configuration(self) -> np.ndarray:
        """The configuration at t = 0 [m, rad]."""
        return self.postures[0]

    def initial_state_of(self, gp) -> np.ndarray:
        """The state at t = 0 in ``gp``'s actuation model."""
        return self.state(gp, 0.0)

    def apply(self, gp) -> None:
        """Write this guess into ``gp.nlp`` (durations, states, controls, wrenches)."""
        nlp = gp.nlp
        T = self.half_period
        weight = gp.robot.mass * GRAVITY
        offset = 0.0
        for phase, duration in zip(gp.phases, self.durations, strict=True):
            feet = gp.contacts[phase.name]
            cs = gp.dynamics[phase.name].contacts
            z = np.zeros(phase.nz)
            for name in feet:
                z[cs.slices[name].start + 1] = weight / len(feet)
            nlp.set_phase_guess(
                phase,
                states=lambda t, o=offset: self.state(gp, min(o + t, T)),
                controls=np.zeros(phase.nu),
                algebraic=z,
                duration=duration,
            )
            offset += duration


def default_guess(gp) -> GaitGuess:
    """Key-posture guess of the gait problem ``gp``: its schedule's key postures at the phase
    durations' guesses."""
    durations = tuple(ph.duration_guess for ph in gp.phases)
    times, postures = gp.schedule.key_postures(gp.robot, gp.stride, durations)
    return GaitGuess(durations, gp.stride.half_period, times, postures)


def _mirrored(robot, q: np.ndarray, shift: float) -> np.ndarray:
    """The configuration Pi q with the legs swapped, moved forward by ``shift`` [m]."""
    out = robot.symmetry.permutation_q() @ q
    out[0] += shift
    return out


def walk_key_postures(robot, stride: Stride, durations: Sequence[float]):
    """Key postures of a walk: mirrored double support at 0, mid swing at t_s / 2, double
    support at t_s and T_h.  Returns (knot times [s], configurations)."""
    L, T = stride.step_length, stride.half_period
    left, right = robot.feet[0].name, robot.feet[1].name
    lift = stride.clearance + SWING_LIFT
    t_s = durations[0]
    q_end = solve_posture(
        robot, {left: FootTarget(0.0, 0.0), right: FootTarget(L, 0.0)}, q_start=robot.q_reference()
    )
    q0 = _mirrored(robot, q_end, -L)
    q_mid = solve_posture(
        robot,
        {left: FootTarget(0.0, 0.0), right: FootTarget(0.0, lift)},
        q_start=0.5 * (q0 + q_end),
    )
    return [0.0, 0.5 * t_s, t_s, T], [q0, q_mid, q_end, q_end]


def run_key_postures(robot, stride: Stride, durations: Sequence[float]):
    """Key postures of a run: lift-off at 0, touchdown at t_s, mirrored lift-off at T_h.
    Returns (knot times [s], configurations)."""
    L, T = stride.step_length, stride.half_period
    left, right = robot.feet[0].name, robot.feet[1].name
    lift = stride.clearance + SWING_LIFT
    t_s = durations[0]
    ahead = RUN_AHEAD * L
    q0 = solve_posture(
        robot,
        {left: FootTarget(0.0, 0.0), right: FootTarget(ahead, lift)},
        q_start=robot.q_reference(),
    )
    q_touch = solve_posture(
        robot,
        {right: FootTarget(L, 0.0), left: FootTarget((L + ahead) * t_s / T, lift)},
        q_start=q0,
    )
    return [0.0, t_s, T], [q0, q_touch, _mirrored(robot, q0, L)]


def soft_guess_from_rigid(gp_soft, rigid_solution, stiffness: float | None = None) -> None:
    """Seed a series-elastic gait problem with a solved rigid gait of the same stride and mesh.

    The link trajectories, wrenches, impulses and phase durations are copied.  The springs take
    over the link-side part of the rigid torque, ``tau = u - B v - S tau_rotor`` (eq. (1)-(2)
    with the motor's inertia and damping moved to the motor side; ``tau_rotor`` the generalised
    force of the rigid model's motor inertia, :meth:`RigidActuation.rotor_force`), so that the
    actuated rows of the link dynamics of eq. (3) hold at the collocation points:
    ``theta = chi + tau / k``.  ``tau`` jumps where the rigid
    control does, so at the interval boundaries the two one-sided values are averaged (theta is a
    continuous state).  ``dtheta`` is the derivative of the interval polynomial of theta and the
    motor torque of each interval is the least-squares fit of ``I theta_ddot + B dtheta + K delta``
    over its collocation points.  ``k`` is the problem's stiffness guess unless given, clipped to
    the stiffness bounds [N m/rad].
    """
    nlp = gp_soft.nlp
    act = gp_soft.actuation_model
    if not act.is_elastic:
        raise ValueError("soft_guess_from_rigid needs a series-elastic gait problem")
    k_param_problem, k_param, k = _stiffness_guess(gp_soft, stiffness)
    for phase in gp_soft.phases:
        x_b, x_c, u_soft = _lift_rigid_phase(gp_soft, rigid_solution.phase(phase.name), k)
        nlp.guess[nlp.variables(phase, Block.X).indices] = x_b
        nlp.guess[nlp.variables(phase, Block.XC).indices] = x_c
        nlp.guess[nlp.variables(phase, Block.U).indices] = u_soft
        nlp.guess[nlp.variables(phase, Block.Z).indices] = rigid_solution.phase(phase.name).z
        dur = nlp.phase_layout(phase).duration
        if dur is not None:
            nlp.guess[dur.indices] = rigid_solution.durations[phase.name]
    for name, value in rigid_solution.impulses.items():
        nlp.guess[nlp.variables(name, Block.IMPULSE).indices] = value
    nlp.guess[nlp.variables(k_param_problem, Block.PARAMETER).indices] = k_param


def _stiffness_guess(gp_soft, stiffness: float | None):
    """(stiffness Parameter, its guessed value, per-joint k [N m/rad]) of a soft problem."""
    act = gp_soft.actuation_model
    k_guess = float(gp_soft.options.stiffness_guess if stiffness is None else stiffness)
    (k_param_problem,) = [p for p in gp_soft.problem.parameters if p.name == "stiffness"]
    k_lo, k_hi = k_param_problem.arrays()[:2]
    k_param = np.clip(np.full(np.shape(k_lo), k_guess), k_lo, k_hi)
    k = np.asarray(act.parameter_map, dtype=float) @ k_param  # per actuated joint
    return k_param_problem, k_param, k


def _node_derivative(traj):
    """(D, collocation method): D (c+1, c+1) is d/dt at the nodes [0, tau_1..tau_c] of an
    interval polynomial of ``traj`` (rows: evaluation node)."""
    col = DirectCollocation(traj.degree, Scheme(traj.scheme))
    return _lagrange_derivative(col.nodes, col.nodes) / traj.h, col


def _lift_rigid_phase(gp_soft, traj, k: np.ndarray):
    """Series-elastic boundary states, collocation states and controls of one rigid phase
    trajectory (see :func:`soft_guess_from_rigid`): ``(x (N+1, nx), xc (N, c, nx), u (N, na))``."""
    act = gp_soft.actuation_model
    I_m = np.asarray(act.motor_inertia, dtype=float)
    B_m = np.asarray(act.motor_damping, dtype=float)
    robot = gp_soft.robot
    nq, nv = robot.model.nq, robot.model.nv
    idx = np.asarray(robot.actuated_v_indices)
    idx_q = np.asarray(act.actuated_q_indices)
    Dn, col = _node_derivative(traj)  # (c+1, c+1), rows: evaluation
    n_int = traj.intervals
    X = np.concatenate([traj.x[:-1, None, :], traj.xc], axis=1)  # (N, c+1, nx) node states
    q, v = X[..., :nq], X[..., nq : nq + nv]
    a = np.einsum("ij,kjn->kin", Dn, v)  # link accelerations at the nodes
    rigid_act = RigidActuation(robot, rotor_inertia=gp_soft.options.rotor_inertia)
    tau = traj.u[:, None, :] - B_m * v[..., idx] - _rotor_torque(rigid_act, q, v, a, idx)
    # one value per boundary node: average of the two sides where the control jumps
    tau_b = np.empty((n_int + 1, idx.size))
    tau_b[0] = tau[0, 0]
    tau_b[1:-1] = 0.5 * (tau[1:, 0] + tau[:-1, -1]) if col.endpoint_coincides else tau[1:, 0]
    tau_b[-1] = tau[-1, -1]
    tau_nodes = tau.copy()
    tau_nodes[:, 0] = tau_b[:-1]
    if col.endpoint_coincides:
        tau_nodes[:, -1] = tau_b[1:]
    theta = q[..., idx_q] + tau_nodes / k
    dtheta = np.einsum("ij,kjn->kin", Dn, theta)
    ddtheta = np.einsum("ij,kjn->kin", Dn, dtheta)
    motor = I_m * ddtheta + B_m * dtheta + k * (theta - q[..., idx_q])
    u_soft = motor[:, 1:, :].mean(axis=1)  # least squares over the collocation points
    lifted = np.concatenate([q, theta, v, dtheta], axis=-1)  # (N, c+1, nx_soft)
    x_b = np.concatenate([lifted[:, 0], lifted[-1:, -1]], axis=0)
    if not col.endpoint_coincides:
        x_b[-1] = np.concatenate(
            [traj.x[-1, :nq], theta[-1, -1], traj.x[-1, nq : nq + nv], dtheta[-1, -1]]
        )
    return x_b, lifted[:, 1:], u_soft


def _seed_joint_stiffness(gp_rigid, seed) -> np.ndarray:
    """Per-joint stiffness [N m/rad] of a series-elastic seed (tied or per joint)."""
    p = np.asarray(seed.parameters.get("stiffness", []), dtype=float).reshape(-1)
    robot = gp_rigid.robot
    act = SeriesElasticActuation(robot, tie_symmetric=p.size != robot.na)
    if p.size != act.np:
        raise ProblemDefinitionError(
            f"soft warm start has {p.size} stiffness values; {robot.name!r} needs {robot.na} "
            f"(per joint) or {act.np} (per pair)"
        )
    return np.asarray(act.parameter_map, dtype=float) @ p


def _rotor_torque(rigid_act, q, v, a, idx) -> np.ndarray:
    """Actuated rows of the rigid model's motor-inertia force at every node, (N, c+1, na)
    [N m] (:meth:`RigidActuation.rotor_force`)."""
    return np.array(
        [
            [rigid_act.rotor_force(qq, vv, aa)[idx] for qq, vv, aa in zip(*node, strict=True)]
            for node in zip(q, v, a, strict=True)
        ]
    )


def _lower_soft_phase(gp_rigid, traj, k: np.ndarray):
    """Rigid ``(x, xc, u)`` of one series-elastic phase trajectory: the link states are kept
    and the control of each interval is the torque the rigid actuator needs for the same link
    motion, ``u = K (theta - chi) + B v + S tau_rotor`` (eq. (3)'s spring torque plus the
    motor's damping and inertia force of the rigid model, eq. (1)-(2)), averaged over the
    interval's collocation points."""
    act = gp_rigid.actuation_model
    robot = gp_rigid.robot
    nq, nv, na = robot.model.nq, robot.model.nv, robot.na
    idx = np.asarray(robot.actuated_v_indices)
    idx_q = np.asarray(act.actuated_q_indices)
    B_m = np.asarray(act.motor_damping, dtype=float)
    Dn, _ = _node_derivative(traj)
    X = np.concatenate([traj.x[:-1, None, :], traj.xc], axis=1)  # (N, c+1, nx_soft)
    lay = StateLayout(nq, nv, na, elastic=True)
    q, theta, v = lay.take(X, "q"), lay.take(X, "theta"), lay.take(X, "v")
    a = np.einsum("ij,kjn->kin", Dn, v)
    u = k * (theta - q[..., idx_q]) + B_m * v[..., idx] + _rotor_torque(act, q, v, a, idx)
    keep = np.r_[lay.q, lay.v]
    return traj.x[:, keep], traj.xc[..., keep], u[:, 1:, :].mean(axis=1)


def lift_across_actuations(gp, seed):
    """Seed ``gp`` with a result of the other actuation (or return a seed of its own).

    rigid seed, soft ``gp``: the lift of :func:`soft_guess_from_rigid` (springs carry the
    link-side part of the rigid torque, k = the problem's stiffness guess); soft seed, rigid
    ``gp``: the motor states are dropped and the rigid torque is the spring torque plus the
    motor damping and inertia terms, ``u = K (theta - chi) + B v + S tau_rotor``.

    Returns:
        ``seed`` itself when it has ``gp``'s actuation; None when the seed has ``gp``'s mesh and
        the lifted trajectories were written into ``gp.nlp.guess`` (for a rigid seed by
        :func:`soft_guess_from_rigid` itself, as the solver seeds soft gaits); otherwise a new
        Solution on the seed's mesh, which :func:`biped_opt.ocp.solver.guess_from_solution`
        resamples onto ``gp``'s.

    Raises ProblemDefinitionError when the seed is not a half cycle of the same robot and gait
    (its phases, joints and actuators must match ``gp``'s).
    """
    kind = _seed_actuation(gp, seed)
    target = Actuation.SOFT if gp.actuation_model.is_elastic else Actuation.RIGID
    if kind is target:
        return seed
    same_mesh = _same_mesh(gp, seed)
    if target is Actuation.SOFT and same_mesh:
        soft_guess_from_rigid(gp, seed)
        return None
    lifted = copy.deepcopy(seed)
    if target is Actuation.SOFT:
        _, k_param, k = _stiffness_guess(gp, None)
        for name, tr in lifted.phases.items():
            tr.x, tr.xc, tr.u = _lift_rigid_phase(gp, seed.phases[name], k)
        lifted.parameters = {"stiffness": k_param}
    else:
        k = _seed_joint_stiffness(gp, seed)
        for name, tr in lifted.phases.items():
            tr.x, tr.xc, tr.u = _lower_soft_phase(gp, seed.phases[name], k)
        lifted.parameters = {}
    lifted.signature = []
    lifted.lam_x = lifted.lam_g = None
    if same_mesh:
        _write_guess(gp, lifted)
        return None
    return lifted


def _seed_actuation(gp, seed) -> Actuation:
    """The seed's actuation from its state size; a
    ProblemDefinitionError if it is neither or its phases are not ``gp``'s."""
    robot = gp.robot
    nq, na = robot.model.nq, robot.na
    names = [ph.name for ph in gp.phases]
    if sorted(seed.phases) != sorted(names):
        raise ProblemDefinitionError(
            f"warm start has phases {sorted(seed.phases)}; this {gp.gait} problem "
            f"has {names}: a warm start must be a result of the same gait"
        )
    widths = sorted({tr.x.shape[1] for tr in seed.phases.values()})
    sizes = {2 * nq: Actuation.RIGID, 2 * nq + 2 * na: Actuation.SOFT}
    kind = sizes.get(widths[0]) if len(widths) == 1 else None
    if kind is None:
        raise ProblemDefinitionError(
            f"warm start has states of size {widths}; {robot.name!r} has {2 * nq} (rigid) or "
            f"{2 * nq + 2 * na} (soft): a warm start must be a result of the same robot "
            f"({nq} coordinates, {na} actuators)"
        )
    return kind


def _same_mesh(gp, seed) -> bool:
    """True when every phase of ``seed`` has ``gp``'s intervals, degree and scheme."""
    nlp = gp.nlp
    return all(
        seed.phases[ph.name].intervals == nlp.variables(ph, Block.U).indices.shape[0]
        and seed.phases[ph.name].degree == int(nlp.method.degree)
        and seed.phases[ph.name].scheme == nlp.method.scheme.value
        for ph in gp.phases
    )


def _write_guess(gp, seed) -> None:
    """Write a solution of ``gp``'s mesh and layout into ``gp.nlp.guess`` block by block."""
    nlp = gp.nlp
    for phase in gp.phases:
        tr = seed.phases[phase.name]
        for block, values in ((Block.X, tr.x), (Block.XC, tr.xc), (Block.U, tr.u), (Block.Z, tr.z)):
            nlp.guess[nlp.variables(phase, block).indices] = values
        dur = nlp.phase_layout(phase).duration
        if dur is not None:
            nlp.guess[dur.indices] = seed.durations[phase.name]
    for name, value in seed.impulses.items():
        nlp.guess[nlp.variables(name, Block.IMPULSE).indices] = value
    for prm in gp.problem.parameters:
        if prm.name in seed.parameters:
            nlp.guess[nlp.variables(prm, Block.PARAMETER).indices] = seed.parameters[prm.name]
