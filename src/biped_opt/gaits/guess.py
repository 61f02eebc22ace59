"""Default initial guess of a gait: key postures by inverse kinematics, linearly interpolated.

Walking: the double-support posture at the end of the half cycle (left foot at x = 0, right foot at
x = L), its mirror image shifted back by L at t = 0, and a mid-swing posture with the right foot
above the left one.  Running: the left foot at lift-off at t = 0 with the right foot in the air
ahead of it, the right foot at touchdown (x = L) with the left foot in the air, and the mirror
image of the first posture shifted forward by L at T_h.
Velocities are the time derivatives of the interpolation; motors start undeflected; the stance
foot carries the weight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from biped_opt.gaits.postures import FootTarget, interpolate_postures, solve_posture
from biped_opt.gaits.stride import GRAVITY, Gait


@dataclass
class GaitGuess:
    """Piecewise-linear configuration guess over the two phases of a half cycle.

    Attributes:
        switch_time: guessed t_s [s].
        half_period: T_h [s].
        knot_times: absolute times of the key postures [s].
        postures: the key configurations (nq each).
    """

    switch_time: float
    half_period: float
    knot_times: list[float]
    postures: list[np.ndarray]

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
        return self.postures[0]

    def initial_state_of(self, gp) -> np.ndarray:
        return self.state(gp, 0.0)

    def apply(self, gp) -> None:
        """Write this guess into ``gp.nlp`` (durations, states, controls, wrenches, k)."""
        nlp = gp.nlp
        ph1, ph2 = gp.phases
        t_s, T = self.switch_time, self.half_period
        weight = gp.robot.mass * GRAVITY
        for phase, offset, duration in ((ph1, 0.0, t_s), (ph2, t_s, T - t_s)):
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


def default_guess(gp) -> GaitGuess:
    """Key-posture guess of the gait problem ``gp`` (see the module docstring)."""
    robot = gp.robot
    stride = gp.stride
    L, T = stride.step_length, stride.half_period
    left, right = robot.feet[0].name, robot.feet[1].name
    lift = stride.clearance + 0.02
    t_s = gp.options.first_phase_fraction[stride.gait] * T
    Pq = robot.symmetry.permutation_q()

    def mirrored(q: np.ndarray, shift: float) -> np.ndarray:
        out = Pq @ q
        out[0] += shift
        return out

    q_ref = robot.q_reference()
    if stride.gait is Gait.WALK:
        q_end = solve_posture(
            robot, {left: FootTarget(0.0, 0.0), right: FootTarget(L, 0.0)}, q_start=q_ref
        )
        q0 = mirrored(q_end, -L)
        q_mid = solve_posture(
            robot,
            {left: FootTarget(0.0, 0.0), right: FootTarget(0.0, lift)},
            q_start=0.5 * (q0 + q_end),
        )
        return GaitGuess(t_s, T, [0.0, 0.5 * t_s, t_s, T], [q0, q_mid, q_end, q_end])
    ahead = 0.3 * L
    q0 = solve_posture(
        robot, {left: FootTarget(0.0, 0.0), right: FootTarget(ahead, lift)}, q_start=q_ref
    )
    q_touch = solve_posture(
        robot,
        {right: FootTarget(L, 0.0), left: FootTarget((L + ahead) * t_s / T, lift)},
        q_start=q0,
    )
    q_end = mirrored(q0, L)
    return GaitGuess(t_s, T, [0.0, t_s, T], [q0, q_touch, q_end])


def soft_guess_from_rigid(gp_soft, rigid_solution, stiffness: float | None = None) -> None:
    """Seed a series-elastic gait problem with a solved rigid gait of the same stride and mesh.

    The link trajectories, wrenches, impulses and phase durations are copied; the motors get
    ``theta = chi + u / k`` (the spring carries the rigid joint torque) and ``dtheta = v`` on the
    actuated joints; the motor torques are the rigid torques.  ``k`` is the problem's stiffness
    guess unless given [N m/rad].
    """
    from biped_opt.ocp import Block

    nlp = gp_soft.nlp
    act = gp_soft.actuation_model
    if not act.is_elastic:
        raise ValueError("soft_guess_from_rigid needs a series-elastic gait problem")
    k = float(gp_soft.options.stiffness_guess if stiffness is None else stiffness)
    robot = gp_soft.robot
    nq, nv = robot.model.nq, robot.model.nv
    idx = np.asarray(robot.actuated_v_indices)

    def lift(x_rigid: np.ndarray, u: np.ndarray) -> np.ndarray:
        q, v = x_rigid[..., :nq], x_rigid[..., nq : nq + nv]
        theta = q[..., idx] + u / k
        return np.concatenate([q, theta, v, v[..., idx]], axis=-1)

    for phase in gp_soft.phases:
        traj = rigid_solution.phase(phase.name)
        u = traj.u  # (N, nu)
        u_nodes = np.vstack([u, u[-1:]])  # controls at the boundary states
        nlp.guess[nlp.variables(phase, Block.X).indices] = lift(traj.x, u_nodes)
        nlp.guess[nlp.variables(phase, Block.XC).indices] = lift(traj.xc, u[:, None, :])
        nlp.guess[nlp.variables(phase, Block.U).indices] = u
        nlp.guess[nlp.variables(phase, Block.Z).indices] = traj.z
        dur = nlp.phase_layout(phase).duration
        if dur is not None:
            nlp.guess[dur.indices] = rigid_solution.durations[phase.name]
    for name, value in rigid_solution.impulses.items():
        nlp.guess[nlp.variables(name, Block.IMPULSE).indices] = value
    for p in gp_soft.problem.parameters:
        nlp.guess[nlp.variables(p, Block.PARAMETER).indices] = k
