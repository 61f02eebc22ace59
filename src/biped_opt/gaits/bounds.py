"""Which bounds of a solved gait are active, and how hard the optimum pushes on them.

An invented limit (a joint speed bound, the shortest phase, a stiffness range) that binds changes
the optimum; one that does not is harmless.  This module reads the bounds of the decision vector
of a solved :class:`~biped_opt.gaits.builder.GaitProblem` and the bound multipliers IPOPT
returned (``lam_x``: minus the sensitivity of the optimal cost to the bound, in units of the
cost per unit of the variable) and reports every bound the solution sits on.
"""

from __future__ import annotations

import numpy as np

from biped_opt.ocp import Block

ACTIVE_TOLERANCE = 1e-6
"""A variable within ``ACTIVE_TOLERANCE * (1 + |bound|)`` of a finite bound sits on it."""

NEAR_TOLERANCE = 1e-3
"""A variable within ``NEAR_TOLERANCE * (1 + |bound|)`` of a bound whose multiplier is at least
:data:`ACTIVE_MULTIPLIER` (with the sign of that side) sits on it too: an interior-point
optimum stays a small distance inside an active bound (the barrier), farther than
:data:`ACTIVE_TOLERANCE` when the variable is little scaled; a solved soft run had its three
stiffness parameters 1e-5 to 6e-5 below their caps with multipliers 1.5e-3 to 1.2e-2."""

ACTIVE_MULTIPLIER = 1e-6
"""Smallest bound multiplier [cost per unit of the variable] that marks a near bound active;
an inactive bound's multiplier at an IPOPT optimum is the barrier parameter over the distance,
orders of magnitude below."""


def _side(value: float, lo: float, hi: float, lam: float = 0.0) -> str | None:
    """The bound ``value`` sits on (``lam``: its multiplier, negative on a lower bound)."""
    if np.isfinite(lo) and value - lo <= ACTIVE_TOLERANCE * (1.0 + abs(lo)):
        return "lower"
    if np.isfinite(hi) and hi - value <= ACTIVE_TOLERANCE * (1.0 + abs(hi)):
        return "upper"
    if (
        np.isfinite(lo)
        and lam <= -ACTIVE_MULTIPLIER
        and value - lo <= NEAR_TOLERANCE * (1.0 + abs(lo))
    ):
        return "lower"
    if (
        np.isfinite(hi)
        and lam >= ACTIVE_MULTIPLIER
        and hi - value <= NEAR_TOLERANCE * (1.0 + abs(hi))
    ):
        return "upper"
    return None


def _node_bounds(nlp, w, lam, blocks, names: list[str], phase: str) -> list[dict]:
    """Bounds active at some node of the given blocks, grouped by variable and side."""
    groups: dict[tuple[str, str], dict] = {}
    for blk in blocks:
        idx = blk.indices.reshape(-1, blk.indices.shape[-1])
        for col, name in enumerate(names):
            for i in idx[:, col]:
                side = _side(float(w[i]), float(nlp.lbx[i]), float(nlp.ubx[i]), float(lam[i]))
                if side is None:
                    continue
                key = (name, side)
                bound = float(nlp.lbx[i] if side == "lower" else nlp.ubx[i])
                g = groups.setdefault(
                    key,
                    {
                        "phase": phase,
                        "variable": name,
                        "side": side,
                        "bound": bound,
                        "nodes": 0,
                        "max_multiplier": 0.0,
                    },
                )
                g["nodes"] += 1
                g["max_multiplier"] = max(g["max_multiplier"], abs(float(lam[i])))
    return list(groups.values())


def _scalar_bound(nlp, w, lam, i: int) -> dict:
    value, lo, hi = float(w[i]), float(nlp.lbx[i]), float(nlp.ubx[i])
    return {
        "value": value,
        "lower": lo,
        "upper": hi,
        "active": _side(value, lo, hi, float(lam[i])),
        "multiplier": float(lam[i]),
    }


def active_bounds(gp, solution) -> dict:
    """The bounds a solved gait sits on.

    Args:
        gp: the solved :class:`~biped_opt.gaits.builder.GaitProblem` (its NLP holds the bounds).
        solution: its :class:`~biped_opt.ocp.Solution`.

    Returns:
        A JSON-able dict:

        * ``states``: one entry per (phase, state, side) that is on its bound at some node:
          ``variable`` (e.g. ``v[7]``, ``dtheta[left_knee]``), ``side``, ``bound``, ``nodes``
          (how many boundary and collocation states) and ``max_multiplier``.  Joint and motor
          speed limits show up here.
        * ``torques``: the same for the motor torques (``u[joint]``).
        * ``durations``: per phase ``value`` [s], ``lower``, ``upper``, ``active``
          (``"lower"``/``"upper"``/None).  The staged solve fixes the durations in its last
          IPOPT call, so the duration multipliers are those of the fixed value; the switching
          time's sensitivity is ``switch_time_gradient`` in the result.
        * ``stiffness``: per stiffness parameter label the same plus ``multiplier``
          [cost / (N m/rad)].
    """
    nlp = gp.nlp
    w = np.asarray(solution.w, dtype=float)
    lam = np.zeros_like(w) if solution.lam_x is None else np.asarray(solution.lam_x, float)
    act = gp.actuation_model
    label = _state_labels(gp, act.state_names())
    torque_names = [f"u[{j}]" for j in gp.robot.actuated_joints]
    out: dict = {"states": [], "torques": [], "durations": {}, "stiffness": {}}
    for ph in gp.phases:
        lay = nlp.phase_layout(ph)
        out["states"] += _node_bounds(nlp, w, lam, (lay.x, lay.xc), label, ph.name)
        out["torques"] += _node_bounds(nlp, w, lam, (lay.u,), torque_names, ph.name)
        if lay.duration is not None:
            out["durations"][ph.name] = _scalar_bound(nlp, w, lam, int(lay.duration.indices[0]))
    for prm in gp.problem.parameters:
        if prm.name != "stiffness":
            continue
        idx = nlp.variables(prm, Block.PARAMETER).indices.reshape(-1)
        for lab, i in zip(act.parameter_labels, idx, strict=True):
            out["stiffness"][lab] = _scalar_bound(nlp, w, lam, int(i))
    return out


def _state_labels(gp, raw: list[str]) -> list[str]:
    """State names with joint names for the joint coordinates (``q[3]`` -> ``q[left_hip]``;
    planar models have nq == nv, so ``v[i]`` is the rate of the coordinate ``q[i]``)."""
    model = gp.robot.model
    by_index = {}
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        if j.nq == 1:
            by_index[int(j.idx_q)] = model.names[jid]
    out = []
    for name in raw:
        head, _, rest = name.partition("[")
        key = rest.rstrip("]")
        if head in ("q", "v") and key.isdigit() and int(key) in by_index:
            out.append(f"{head}[{by_index[int(key)]}]")
        else:
            out.append(name)
    return out


def binding_summary(bounds: dict) -> list[str]:
    """Short human-readable names of the active bounds (for a one-line verdict)."""
    items = [f"{s['variable']} {s['side']} ({s['phase']})" for s in bounds["states"]]
    items += [f"{s['variable']} {s['side']} ({s['phase']})" for s in bounds["torques"]]
    items += [f"duration {p} {d['active']}" for p, d in bounds["durations"].items() if d["active"]]
    items += [f"stiffness {k} {d['active']}" for k, d in bounds["stiffness"].items() if d["active"]]
    return items
