"""Independent verification of a solved gait.

Two checks, both numeric and both independent of the NLP's own constraint evaluation:

1. **Re-simulation with numeric Pinocchio.**  The constrained dynamics of each phase (eqs. (1)-(4))
   are rebuilt from ``pinocchio.crba``, ``pinocchio.nonLinearEffects``, frame Jacobians
   (``LOCAL_WORLD_ALIGNED`` rows (0, 2, 4) of a flat foot, (0, 2) of a point foot, (x, z) of
   ``frame_b`` minus ``frame_a`` of each loop) and the frame classical accelerations at zero joint
   acceleration (the drift ``Jdot v``) -- not from the CasADi functions the NLP used.  The KKT
   system ``[M -J^T; J 0] [a; w] = [tau - h; -Jdot v]`` is solved with numpy, the actuation is rigid
   (eqs. (1)-(2): the motor inertia on the driven links or as armature, as the actuation model
   places it, and ``S^T (u - B v_act)``) or series elastic
   (eq. (3): links driven by ``S^T K (theta - chi)``, motors
   ``I theta_ddot + B theta_dot + K (theta - chi) = u``), the controls are the solved piecewise
   constant ones and the integrator is classical RK4 with ``substeps`` steps per collocation
   interval.  The touchdown applies the numeric impact map (eq. (5)) with the post-impact contact
   set.

   * ``resim_drift_local``: every interval is re-simulated from the collocated state at its start
     and compared with the collocated state at its end (a multiple-shooting check of the
     transcription accuracy; small for a correct solution, large when the trajectory does not
     satisfy the dynamics).
   * ``resim_drift_halfcycle``: one open-loop simulation of the whole half cycle from the
     collocated initial state, compared at every interval boundary.  Gaits are open-loop
     unstable, so this figure may grow large; it is reported, not judged.

   **No Baumgarte stabilisation** is used: the contacts are imposed at the acceleration level
   only (as in the NLP), so the simulated trajectory may drift off the position/velocity
   constraints.  Over one interval this drift is of the order of the integration error; over the
   half cycle it is reported as ``resim_constraint_halfcycle`` (max |c(q) - c(q_0)| and |J v| over
   the boundaries of each phase) so that a large ``resim_drift_halfcycle`` can be told apart from a
   constraint blow-up.

   State errors are infinity norms of the state difference in the state's own units
   ([m], [rad], [m/s], [rad/s]; mixed, not scaled).

2. **Collocation defect on a finer grid.**  The phase's implicit DAE residual
   ``phase.dynamics(x, xdot, z, u, p)`` (the function the NLP collocated, eq. (8)) is evaluated at
   ``fine_factor`` points strictly inside every interval, with ``x`` from the interval's
   collocation polynomial, ``xdot`` its exact derivative (the Lagrange basis through
   ``[0, tau_1..tau_c]`` differentiated analytically), ``z`` the Lagrange polynomial through the
   collocation points and ``u`` the interval's control.  At the collocation points themselves the
   residual is what the NLP drove to zero (reported as ``collocation_defect_max`` for reference);
   between them it measures how well the polynomial solves the DAE.  The residual rows carry the
   units of their equations ([rad/s] or [m/s] kinematic rows, [N m] or [N] force rows, [m/s^2]
   or [rad/s^2] constraint rows); per-block maxima are given per phase.

3. **Loop closures.**  The position gap and gap rate of every loop closure (eq. (4b) of the
   loops) at every interval-boundary and collocation state of the solution
   (:func:`loop_closure_residual`); a linkage counts as closed when the gap stays within
   :data:`LOOP_GAP_LIMIT`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from biped_opt.errors import ProblemDefinitionError

__all__ = [
    "LOOP_GAP_LIMIT",
    "NumericPhaseDynamics",
    "loop_closure_residual",
    "perturbed_controls",
    "state_labels",
    "verify_gait",
]

_PLANAR_ROWS = {"flat": (0, 2, 4), "point": (0, 2)}
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


# ------------------------------------------------------------------------------- numeric model
CONSISTENT_DRIFT = 1e-2
"""Largest local re-simulation drift (max state error within one interval, in the state's own
units) of a gait that is treated as dynamically consistent."""

LOOP_GAP_LIMIT = 1e-8
"""Largest loop-closure gap [m] (planar distance between the two frames of a loop closure, over
every interval-boundary and collocation state of every phase) of a gait whose linkages are
treated as closed."""


@dataclass(frozen=True)
class _Row:
    """Constraint block: ``sign_b * frame_b (rows) - frame_a (rows)`` (frame_a optional)."""

    frame_b: int
    frame_a: int | None
    rows: tuple[int, ...]


class NumericPhaseDynamics:
    """Constrained dynamics and impact map of one contact set, in numeric Pinocchio.

    Args:
        gp: the :class:`~biped_opt.gaits.builder.GaitProblem` (robot, actuation model).
        feet: names of the feet in contact (the loops of ``robot.loops`` are always active).
        parameters: the NLP parameter vector p (the stiffness parameters for SEA, empty for
            rigid); ``k = actuation_model.parameter_map @ p`` [N m/rad].

    Wrench layout and sign follow design.md: ``M a + h = tau + J^T w``.
    """

    def __init__(self, gp, feet: tuple[str, ...], parameters: np.ndarray | None = None) -> None:
        robot = gp.robot
        self.act = gp.actuation_model
        self.model = self.act.link_model  # robot.model, with rigid rotors on their links
        self.data = self.model.createData()
        self.nq, self.nv = int(self.model.nq), int(self.model.nv)
        if self.nq != self.nv:
            raise ProblemDefinitionError(
                f"verification needs a planar model with nq == nv; got nq={self.nq}, nv={self.nv}"
            )
        by_name = {f.name: f for f in robot.feet}
        blocks: list[_Row] = []
        for name in feet:
            if name not in by_name:
                raise ProblemDefinitionError(
                    f"unknown foot {name!r} in the contact set; feet: {list(by_name)}"
                )
            foot = by_name[name]
            blocks.append(_Row(self._fid(foot.frame), None, _PLANAR_ROWS[foot.kind]))
        for lp in getattr(robot, "loops", ()):
            blocks.append(_Row(self._fid(lp.frame_b), self._fid(lp.frame_a), (0, 2)))
        self.blocks = tuple(blocks)
        self.m = sum(len(b.rows) for b in blocks)
        self.na = self.act.na
        self.idx_q = np.asarray(self.act.actuated_q_indices, dtype=int)
        self.idx_v = np.asarray(self.act.actuated_v_indices, dtype=int)
        self.inertia = np.array([float(a.motor_inertia) for a in robot.actuators])
        self.damping = np.array([float(a.motor_damping) for a in robot.actuators])
        self.elastic = bool(self.act.is_elastic)
        p = np.zeros(0) if parameters is None else np.asarray(parameters, float).reshape(-1)
        if self.elastic:
            P = np.asarray(self.act.parameter_map, dtype=float)
            if p.size != P.shape[1]:
                raise ProblemDefinitionError(
                    f"series-elastic verification needs {P.shape[1]} stiffness parameters "
                    f"(parameter_map {P.shape}); got {p.size}"
                )
            self.k = P @ p
            if np.any(self.inertia <= 0):
                raise ProblemDefinitionError(
                    "series-elastic simulation needs a positive motor_inertia on every actuator; "
                    f"got {self.inertia.tolist()}"
                )
        else:
            self.k = None
        self.armature = np.asarray(self.act.link_armature(), dtype=float)

    def _fid(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise ProblemDefinitionError(f"frame {name!r} is not in the model")
        return int(self.model.getFrameId(name))

    # ---- state layout ---------------------------------------------------------------------
    def split(self, x: np.ndarray):
        """(q, v, theta, dtheta) of a state (theta/dtheta None for rigid)."""
        nq, nv, na = self.nq, self.nv, self.na
        if self.elastic:
            return x[:nq], x[nq + na : nq + na + nv], x[nq : nq + na], x[nq + na + nv :]
        return x[:nq], x[nq:], None, None

    # ---- kinematics -----------------------------------------------------------------------
    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        """J (m x nv) of the active contacts and loops at q (forward kinematics done here)."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        out = np.zeros((self.m, self.nv))
        r = 0
        for b in self.blocks:
            J = pin.getFrameJacobian(model, data, b.frame_b, _LWA)
            if b.frame_a is not None:
                J = J - pin.getFrameJacobian(model, data, b.frame_a, _LWA)
            n = len(b.rows)
            out[r : r + n] = J[list(b.rows)]
            r += n
        return out

    def constraint_drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Jdot v (m,) [m/s^2 | rad/s^2]: frame classical accelerations at a = 0."""
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q, v, np.zeros(self.nv))
        out = np.zeros(self.m)
        r = 0
        for b in self.blocks:
            acc = pin.getFrameClassicalAcceleration(model, data, b.frame_b, _LWA).vector
            if b.frame_a is not None:
                acc = acc - pin.getFrameClassicalAcceleration(model, data, b.frame_a, _LWA).vector
            n = len(b.rows)
            out[r : r + n] = acc[list(b.rows)]
            r += n
        return out

    def constraint_position(self, q: np.ndarray) -> np.ndarray:
        """c(q) (m,): foot (x, z[, pitch]) [m, rad] and loop gaps (x_b - x_a, z_b - z_a) [m]."""
        model, data = self.model, self.data
        pin.framesForwardKinematics(model, data, q)
        out = np.zeros(self.m)
        r = 0
        for b in self.blocks:
            Mb = data.oMf[b.frame_b]
            vals = [Mb.translation[0], Mb.translation[2]]
            if b.frame_a is not None:
                Ma = data.oMf[b.frame_a]
                vals = [vals[0] - Ma.translation[0], vals[1] - Ma.translation[2]]
            elif len(b.rows) == 3:
                R = Mb.rotation
                vals.append(np.arctan2(R[0, 2], R[0, 0]))
            n = len(b.rows)
            out[r : r + n] = vals
            r += n
        return out

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Link mass matrix (+ the rigid motor inertia, on the links or as armature) [kg m^2]."""
        M = np.array(pin.crba(self.model, self.data, q))
        M = np.triu(M) + np.triu(M, 1).T  # crba may fill the upper triangle only
        return M + np.diag(self.armature)

    # ---- dynamics -------------------------------------------------------------------------
    def _kkt(self, M, J, rhs_a, rhs_c):
        nv, m = self.nv, self.m
        K = np.zeros((nv + m, nv + m))
        K[:nv, :nv] = M
        K[:nv, nv:] = -J.T
        K[nv:, :nv] = J
        sol = np.linalg.solve(K, np.concatenate([rhs_a, rhs_c]))
        return sol[:nv], sol[nv:]

    def xdot(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(xdot, w) of the constrained dynamics at state x, motor torques u [N m]."""
        q, v, theta, dtheta = self.split(x)
        M = self.mass_matrix(q)
        h = np.array(pin.nonLinearEffects(self.model, self.data, q, v))
        tau = np.zeros(self.nv)
        if self.elastic:
            spring = self.k * (theta - q[self.idx_q])
            tau[self.idx_v] = spring
            theta_ddot = (u - self.damping * dtheta - spring) / self.inertia
        else:
            tau[self.idx_v] = u - self.damping * v[self.idx_v]
        J = self.constraint_jacobian(q)
        drift = self.constraint_drift(q, v)
        a, w = self._kkt(M, J, tau - h, -drift)
        if self.elastic:
            return np.concatenate([v, dtheta, a, theta_ddot]), w
        return np.concatenate([v, a]), w

    def impact(self, x_minus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Inelastic impact, eq. (5): (x_plus, Lambda [N s | N m s]) with this contact set."""
        q, v, theta, dtheta = self.split(x_minus)
        M = self.mass_matrix(q)
        J = self.constraint_jacobian(q)
        dv, lam = self._kkt(M, J, np.zeros(self.nv), -J @ v)
        x_plus = x_minus.copy()
        nq, na = self.nq, self.na
        off = nq + na if self.elastic else nq
        x_plus[off : off + self.nv] = v + dv
        return x_plus, lam

    def rk4(self, x: np.ndarray, u: np.ndarray, duration: float, steps: int) -> np.ndarray:
        """Classical RK4 over ``duration`` [s] in ``steps`` equal steps, u constant."""
        dt = duration / steps
        for _ in range(steps):
            k1 = self.xdot(x, u)[0]
            k2 = self.xdot(x + 0.5 * dt * k1, u)[0]
            k3 = self.xdot(x + 0.5 * dt * k2, u)[0]
            k4 = self.xdot(x + dt * k3, u)[0]
            x = x + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        return x


# ------------------------------------------------------------------------------- helpers
def state_labels(gp) -> list[str]:
    """Names of the state components: ``q[<joint>]``, ``theta[<joint>]``, ``v[...]``,
    ``dtheta[...]`` (joint names of ``robot.model``)."""
    model = gp.robot.model
    act = gp.actuation_model
    by_q = {}
    for j in range(1, model.njoints):
        jm = model.joints[j]
        for i in range(jm.nq):
            by_q[jm.idx_q + i] = model.names[j]
    by_v = {}
    for j in range(1, model.njoints):
        jm = model.joints[j]
        for i in range(jm.nv):
            by_v[jm.idx_v + i] = model.names[j]
    qn = [f"q[{by_q.get(i, i)}]" for i in range(model.nq)]
    vn = [f"v[{by_v.get(i, i)}]" for i in range(model.nv)]
    if act.is_elastic:
        an = list(act.actuated_joints)
        return qn + [f"theta[{a}]" for a in an] + vn + [f"dtheta[{a}]" for a in an]
    return qn + vn


def _parameter_vector(gp, solution) -> np.ndarray:
    parts = []
    for par in gp.problem.parameters:
        if par.name not in solution.parameters:
            raise ProblemDefinitionError(
                f"solution has no parameter {par.name!r}; it has {list(solution.parameters)}"
            )
        parts.append(np.asarray(solution.parameters[par.name], dtype=float).reshape(-1))
    return np.concatenate(parts) if parts else np.zeros(0)


def _stiffness_parameters(gp, solution) -> np.ndarray | None:
    if not gp.actuation_model.is_elastic:
        return None
    if "stiffness" not in solution.parameters:
        raise ProblemDefinitionError(
            "a series-elastic gait's solution needs the parameter 'stiffness' [N m/rad]; it has "
            f"{list(solution.parameters)}"
        )
    return np.asarray(solution.parameters["stiffness"], dtype=float).reshape(-1)


def _lagrange_values_and_derivatives(nodes: np.ndarray, s: np.ndarray):
    """Lagrange basis through ``nodes`` and its derivative at ``s``: two (len(s), n) arrays."""
    n = nodes.size
    val = np.ones((s.size, n))
    der = np.zeros((s.size, n))
    for j in range(n):
        others = [nodes[m] for m in range(n) if m != j]
        denom = np.prod([nodes[j] - t for t in others])
        factors = np.stack([s - t for t in others], axis=1) if others else np.ones((s.size, 0))
        val[:, j] = np.prod(factors, axis=1) / denom
        for i in range(len(others)):
            rest = np.delete(factors, i, axis=1)
            der[:, j] += np.prod(rest, axis=1) / denom
    return val, der


def _row_blocks(gp, phase) -> list[tuple[str, slice]]:
    """Named row blocks of the implicit residual (layout of ConstrainedDynamics.implicit)."""
    act = gp.actuation_model
    nq, nv, na = act.nq, act.nv, act.na
    nz = phase.nz
    if act.is_elastic:
        out = [
            ("kinematic", slice(0, nq + na)),
            ("link_dynamics", slice(nq + na, nq + na + nv)),
            ("motor_dynamics", slice(nq + na + nv, nq + 2 * na + nv)),
        ]
        # rows are [qdot - v; thetadot - dtheta; link; motor; J a - gamma]
        k = nq + na + nv + na
    else:
        out = [("kinematic", slice(0, nq)), ("link_dynamics", slice(nq, nq + nv))]
        k = nq + nv
    if nz:
        out.append(("constraint_acceleration", slice(k, k + nz)))
    return out


# ------------------------------------------------------------------------------- checks
def _fine_defect(gp, solution, fine_factor: int) -> dict:
    p = _parameter_vector(gp, solution)
    out = {}
    for phase in gp.phases:
        tr = solution.phase(phase.name)
        N, h = tr.intervals, tr.h
        nodes = np.concatenate([[0.0], tr.tau])
        s = (np.arange(fine_factor) + 0.5) / fine_factor
        Lx, dLx = _lagrange_values_and_derivatives(nodes, s)
        Lz = _lagrange_values_and_derivatives(np.asarray(tr.tau), s)[0]
        X, XD, Z, U = [], [], [], []
        for k in range(N):
            pts = np.vstack([tr.x[k][None, :], tr.xc[k]])
            X.append(Lx @ pts)
            XD.append(dLx @ pts / h)
            Z.append(Lz @ tr.z[k] if phase.nz else np.zeros((fine_factor, 0)))
            U.append(np.repeat(tr.u[k][None, :], fine_factor, axis=0))
        X, XD, Z, U = (np.vstack(a) for a in (X, XD, Z, U))
        n = X.shape[0]
        F = phase.dynamics.map(n)
        R = np.array(F(X.T, XD.T, Z.T, U.T, np.repeat(p[:, None], n, axis=1))).T  # (n, rows)
        # the same residual at the collocation points (what the NLP constrained)
        _, dLc = _lagrange_values_and_derivatives(nodes, np.asarray(tr.tau))
        Rc = []
        Fc = phase.dynamics.map(len(tr.tau))
        for k in range(N):
            pts = np.vstack([tr.x[k][None, :], tr.xc[k]])
            xd = dLc @ pts / h
            pc = np.repeat(p[:, None], len(tr.tau), axis=1)
            uc = np.repeat(tr.u[k][:, None], len(tr.tau), axis=1)
            Rc.append(np.array(Fc(tr.xc[k].T, xd.T, tr.z[k].T, uc, pc)).T)
        Rc = np.vstack(Rc)
        blocks = {name: float(np.max(np.abs(R[:, sl]))) for name, sl in _row_blocks(gp, phase)}
        worst_row = int(np.unravel_index(np.argmax(np.abs(R)), R.shape)[1])
        out[phase.name] = {
            "fine_defect_max": float(np.max(np.abs(R))),
            "fine_defect_rms": float(np.sqrt(np.mean(R**2))),
            "fine_defect_blocks": blocks,
            "fine_defect_worst_row": worst_row,
            "collocation_defect_max": float(np.max(np.abs(Rc))),
            "fine_points": int(n),
        }
    return out


def _resimulate(gp, solution, substeps: int) -> dict:
    kp = _stiffness_parameters(gp, solution)
    labels = state_labels(gp)
    models = {ph.name: NumericPhaseDynamics(gp, gp.contacts[ph.name], kp) for ph in gp.phases}
    result: dict = {"phases": {}}
    # 1. multiple shooting: every interval from its collocated start state
    worst_local = (-1.0, "", "", -1)
    for ph in gp.phases:
        tr = solution.phase(ph.name)
        dyn = models[ph.name]
        errs = np.zeros(tr.intervals)
        for k in range(tr.intervals):
            xe = dyn.rk4(np.asarray(tr.x[k], float), np.asarray(tr.u[k], float), tr.h, substeps)
            diff = np.abs(xe - tr.x[k + 1])
            errs[k] = np.max(diff) if np.all(np.isfinite(diff)) else np.inf
            if errs[k] > worst_local[0]:
                worst_local = (errs[k], labels[int(np.argmax(diff))], ph.name, k)
        result["phases"][ph.name] = {
            "resim_drift_local": float(np.max(errs)),
            "resim_drift_local_per_interval": [float(e) for e in errs],
        }
    result["resim_drift_local"] = float(worst_local[0])
    result["resim_local_worst_state"] = worst_local[1]
    result["resim_local_worst_interval"] = {"phase": worst_local[2], "interval": worst_local[3]}

    # 2. open loop over the half cycle, numeric impact at the switch
    ph1, ph2 = gp.phases
    x = np.asarray(solution.phase(ph1.name).x[0], dtype=float)
    worst = (0.0, labels[0], ph1.name, 0.0)
    completed, t_reached = True, 0.0
    impact_info = {}
    for i, ph in enumerate(gp.phases):
        tr = solution.phase(ph.name)
        dyn = models[ph.name]
        if i == 1:
            trans = gp.problem.transitions[0]
            x_plus, lam = dyn.impact(x)
            # impact map applied to the collocated pre-impact state vs the solved one
            tr_prev = solution.phase(ph1.name)
            xp_col, lam_col = dyn.impact(np.asarray(tr_prev.x[-1], float))
            impact_info = {
                "impact_state_error": float(np.max(np.abs(xp_col - tr.x[0]))),
                # None when the solution carries no impulse of this transition
                "impact_impulse_error": float(
                    np.max(np.abs(lam_col - np.asarray(solution.impulses[trans.name]).ravel()))
                )
                if lam_col.size and trans.name in solution.impulses
                else None,
            }
            x = x_plus
        c0 = dyn.constraint_position(x[: dyn.nq])
        cmax = 0.0
        for k in range(tr.intervals + 1):
            if k > 0:
                try:
                    x = dyn.rk4(x, np.asarray(tr.u[k - 1], float), tr.h, substeps)
                except np.linalg.LinAlgError:
                    x = np.full_like(x, np.nan)
            diff = np.abs(x - tr.x[k])
            if not np.all(np.isfinite(x)):
                completed = False
                break
            t_reached = tr.t0 + k * tr.h
            if np.max(diff) > worst[0]:
                worst = (float(np.max(diff)), labels[int(np.argmax(diff))], ph.name, t_reached)
            q, v, _, _ = dyn.split(x)
            if dyn.m:
                cmax = max(
                    cmax,
                    float(np.max(np.abs(dyn.constraint_position(q) - c0))),
                    float(np.max(np.abs(dyn.constraint_jacobian(q) @ v))),
                )
        result["phases"][ph.name]["resim_constraint_halfcycle"] = cmax
        if not completed:
            break
    result["resim_drift_halfcycle"] = worst[0]
    result["resim_worst_state"] = worst[1]
    result["resim_halfcycle_worst_time"] = worst[3]
    result["resim_halfcycle_completed"] = completed
    result["resim_halfcycle_time_reached"] = float(t_reached)
    result["resim_constraint_halfcycle"] = max(
        result["phases"][p.name].get("resim_constraint_halfcycle", 0.0) for p in gp.phases
    )
    result.update(impact_info)
    return result


def loop_closure_residual(gp, solution) -> dict:
    """Largest loop-closure residuals of a solution over all its states.

    Every interval-boundary state ``x_k`` and every collocation state of every phase is checked
    with numeric Pinocchio: the position gap ``|(x_b - x_a, z_b - z_a)|_inf`` [m] and the gap
    rate ``|(J_b - J_a) v|_inf`` [m/s] of each loop of ``robot.loops`` (eq. (4b) of the loops).

    Returns:
        ``loop_gap`` [m], ``loop_gap_rate`` [m/s] (both 0 for a robot without loops),
        ``loops_closed`` (``loop_gap <= LOOP_GAP_LIMIT``) and per phase ``{"loop_gap",
        "loop_gap_rate"}`` under ``phases``.
    """
    loops_only = NumericPhaseDynamics(gp, (), _stiffness_parameters(gp, solution))
    out: dict = {"phases": {}}
    gap = rate = 0.0
    for ph in gp.phases:
        tr = solution.phase(ph.name)
        states = np.vstack(
            [np.asarray(tr.x, float), np.asarray(tr.xc, float).reshape(-1, tr.x.shape[1])]
        )
        g = r = 0.0
        if loops_only.m:
            for x in states:
                q, v, _, _ = loops_only.split(x)
                g = max(g, float(np.max(np.abs(loops_only.constraint_position(q)))))
                r = max(r, float(np.max(np.abs(loops_only.constraint_jacobian(q) @ v))))
        out["phases"][ph.name] = {"loop_gap": g, "loop_gap_rate": r}
        gap, rate = max(gap, g), max(rate, r)
    out["loop_gap"] = gap
    out["loop_gap_rate"] = rate
    out["loops_closed"] = bool(gap <= LOOP_GAP_LIMIT)
    return out


def verify_gait(gp, solution, substeps: int = 20, fine_factor: int = 8) -> dict:
    """Re-simulate a solved gait with numeric Pinocchio and check its collocation defect.

    Args:
        gp: the :class:`~biped_opt.gaits.builder.GaitProblem` that was solved.
        solution: its :class:`~biped_opt.ocp.Solution` (any status; the checks read the numbers).
        substeps: RK4 steps per collocation interval.
        fine_factor: residual evaluation points strictly inside every interval.

    Returns:
        A JSON-able dict: ``resim_drift_local`` (max over intervals of the infinity-norm
        state error after re-simulating each interval from its collocated start),
        ``resim_drift_halfcycle``
        (max state error of the open-loop half-cycle simulation), ``resim_worst_state`` (the state
        component of that maximum), ``resim_local_worst_state``, ``resim_constraint_halfcycle``,
        ``impact_state_error`` / ``impact_impulse_error`` (numeric impact map of the collocated
        pre-impact state vs the solved post-impact state and impulse), ``fine_defect_max`` /
        ``fine_defect_rms`` (implicit DAE residual between the collocation points, mixed units),
        ``loop_gap`` / ``loop_gap_rate`` / ``loops_closed`` (:func:`loop_closure_residual`),
        and ``phases``: the same per phase.  See the module docstring.
    """
    if int(substeps) < 1 or int(fine_factor) < 1:
        raise ProblemDefinitionError(
            f"substeps and fine_factor must be positive integers; got {substeps}, {fine_factor}"
        )
    missing = [ph.name for ph in gp.phases if ph.name not in solution.phases]
    if missing:
        raise ProblemDefinitionError(
            f"solution lacks the phases {missing}; it has {list(solution.phases)}"
        )
    sim = _resimulate(gp, solution, int(substeps))
    fine = _fine_defect(gp, solution, int(fine_factor))
    loops = loop_closure_residual(gp, solution)
    phases = sim.pop("phases")
    for name, vals in fine.items():
        phases[name].update(vals)
        phases[name].update(loops["phases"][name])
    n_total = sum(v["fine_points"] for v in fine.values())
    rms = np.sqrt(
        sum(v["fine_defect_rms"] ** 2 * v["fine_points"] for v in fine.values()) / n_total
    )
    out = dict(sim)
    out["fine_defect_max"] = float(max(v["fine_defect_max"] for v in fine.values()))
    out["fine_defect_rms"] = float(rms)
    out["collocation_defect_max"] = float(max(v["collocation_defect_max"] for v in fine.values()))
    out["loop_gap"] = loops["loop_gap"]
    out["loop_gap_rate"] = loops["loop_gap_rate"]
    out["loops_closed"] = loops["loops_closed"]
    out["substeps"] = int(substeps)
    out["fine_factor"] = int(fine_factor)
    out["phases"] = phases
    return out


def perturbed_controls(solution, phase: str, interval: int, delta: np.ndarray | float):
    """A deep copy of ``solution`` with ``delta`` [N m] added to the controls of one interval
    (for checking that :func:`verify_gait` detects a trajectory that violates the dynamics)."""
    out = copy.deepcopy(solution)
    tr = out.phase(phase)
    if not 0 <= interval < tr.intervals:
        raise ProblemDefinitionError(
            f"interval {interval} out of range for phase {phase!r} (0..{tr.intervals - 1})"
        )
    u = np.array(tr.u, dtype=float, copy=True)
    u[interval] = u[interval] + np.asarray(delta, dtype=float)
    tr.u = u
    return out
