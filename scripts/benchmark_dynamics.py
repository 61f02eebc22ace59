#!/usr/bin/env python3
"""Benchmark the symbolic dynamics of biped_opt: build time, expression size, evaluation time.

For SoftLegs (or, if it cannot be loaded, a planar chain biped built with pinocchio's API), for
each available backend (builtin, pinocchio) and each actuation model (rigid, SEA):

* build time [ms] and size (``n_instructions``, ``n_nodes``) of rnea, crba, aba, a foot frame
  Jacobian and drift, the implicit residual F, the explicit dynamics f, the impact maps;
* evaluation time [us] of F, of its Jacobian with respect to all its inputs, and of the Hessian of
  a random weighted sum ``lambda^T F`` (CasADi SX virtual machine, numeric inputs; median of
  repeated calls).

Prints a table and, with ``--out``, writes the figures as JSON.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

warnings.filterwarnings("ignore", category=RuntimeWarning, message=".*DeprecatedBool.*")

from biped_opt.dynamics import (  # noqa: E402
    ConstrainedDynamics,
    ContactSet,
    ImpactMap,
    Multibody,
    RigidActuation,
    SeriesElasticActuation,
    pinocchio_casadi_available,
)


def load_benchmark_robot():
    """SoftLegs from the model loader; a chain biped when it is not available."""
    try:
        from biped_opt.model import load_robot

        return load_robot("softlegs"), "softlegs"
    except Exception as exc:  # noqa: BLE001 - any loader failure means: use the fallback
        print(f"SoftLegs not available ({exc}); using the chain biped fallback", file=sys.stderr)
        return _chain_biped(), "chain_biped"


def _chain_biped():
    """A planar 7-link biped (no loops) with Robot-like attributes, as a fallback."""
    from types import SimpleNamespace

    import pinocchio as pin

    model = pin.Model()
    j = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "base_x")
    j = model.addJoint(j, pin.JointModelPZ(), pin.SE3.Identity(), "base_z")
    pelvis = model.addJoint(j, pin.JointModelRY(), pin.SE3.Identity(), "base_pitch")
    model.appendBodyToJoint(
        pelvis, pin.Inertia(3.0, np.zeros(3), 0.05 * np.eye(3)), pin.SE3.Identity()
    )
    feet, actuated = [], []
    for side in ("left", "right"):
        parent = pelvis
        for name, length in (("hip", 0.1), ("knee", 0.4), ("ankle", 0.4)):
            parent = model.addJoint(
                parent,
                pin.JointModelRY(),
                pin.SE3(np.eye(3), np.array([0.0, 0.0, -length])),
                f"{side}_{name}",
            )
            model.appendBodyToJoint(
                parent,
                pin.Inertia(1.0, np.array([0.0, 0.0, -0.2]), 0.01 * np.eye(3)),
                pin.SE3.Identity(),
            )
            actuated.append(f"{side}_{name}")
        model.addFrame(
            pin.Frame(
                f"{side}_sole",
                parent,
                pin.SE3(np.eye(3), np.array([0.03, 0, -0.05])),
                pin.FrameType.OP_FRAME,
            )
        )
        feet.append(SimpleNamespace(name=side, kind="flat", frame=f"{side}_sole"))
    spec = SimpleNamespace(torque_limit=6.0, motor_inertia=0.02, motor_damping=0.08)
    pairs = tuple((f"left_{n}", f"right_{n}") for n in ("hip", "knee", "ankle"))
    return SimpleNamespace(
        model=model,
        actuated_joints=tuple(actuated),
        actuators=tuple(spec for _ in actuated),
        actuated_v_indices=np.array([model.joints[model.getJointId(n)].idx_v for n in actuated]),
        feet=tuple(feet),
        loops=(),
        symmetry=SimpleNamespace(joint_pairs=pairs),
    )


def _timed_build(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, (time.perf_counter() - t0) * 1e3


def _size(f: ca.Function) -> dict:
    return {"n_instructions": int(f.n_instructions()), "n_nodes": int(f.n_nodes())}


def _eval_time_us(f: ca.Function, args: list, repeats: int, batch: int = 200) -> float:
    """Median time of one evaluation [us]: ``f.map(batch)`` on ``batch`` copies of the inputs
    (amortises the Python call overhead), divided by ``batch``."""
    fm = f.map(batch, "serial")
    margs = [np.tile(np.asarray(a, dtype=float).reshape(-1, 1), (1, batch)) for a in args]
    fm(*margs)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fm(*margs)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e6 / batch


def bench(robot, backend: str, kind: str, repeats: int, rng) -> dict:
    """Build times, sizes and evaluation times of one backend and actuation model."""
    record: dict = {
        "backend": backend,
        "actuation": kind,
        "build_ms": {},
        "size": {},
        "eval_us": {},
    }
    t0 = time.perf_counter()
    act = RigidActuation(robot) if kind == "rigid" else SeriesElasticActuation(robot)
    # rigid: the motor inertia sits on the links (RotorInertia.LINK), so the multibody is built
    # on the actuation's link model
    mb = Multibody(getattr(act, "link_model", robot.model), backend=backend)
    dyn = ConstrainedDynamics(mb, act, ContactSet(robot, mb, feet=robot.feet[:1]))
    imp = ImpactMap(mb, act, ContactSet(robot, mb, feet=robot.feet))
    fns = _build_functions(record, _builders(robot, mb, dyn, imp))
    F = fns["F_implicit"]
    ins = [ca.SX.sym(F.name_in(i), F.size1_in(i)) for i in range(F.n_in())]
    z = ca.vertcat(*ins)
    r = F(*ins)
    lam = ca.SX.sym("lam", r.shape[0])
    jac, ms_j = _timed_build(lambda: ca.Function("F_jac", ins, [ca.jacobian(r, z)]))
    hes, ms_h = _timed_build(
        lambda: ca.Function("F_hess", [*ins, lam], [ca.hessian(ca.dot(lam, r), z)[0]])
    )
    record["build_ms"]["F_jacobian"] = ms_j
    record["build_ms"]["F_hessian"] = ms_h
    record["size"]["F_jacobian"] = _size(jac)
    record["size"]["F_hessian"] = _size(hes)
    q = robot.q_reference() if hasattr(robot, "q_reference") else np.zeros(robot.model.nq)
    x = np.concatenate([q, np.zeros(act.nx - act.nq)]) + 0.01 * rng.normal(size=act.nx)
    args = [
        x,
        rng.normal(size=act.nx),
        rng.normal(size=dyn.m),
        rng.normal(size=act.nu),
        rng.uniform(10, 100, act.np),
    ]
    record["eval_us"]["F"] = _eval_time_us(F, args, repeats)
    record["eval_us"]["F_jacobian"] = _eval_time_us(jac, args, repeats)
    record["eval_us"]["F_hessian"] = _eval_time_us(
        hes, [*args, rng.normal(size=r.shape[0])], repeats
    )
    record["eval_us"]["f_explicit"] = _eval_time_us(
        fns["f_explicit"], [args[0], args[3], args[4]], repeats
    )
    record["total_build_s"] = time.perf_counter() - t0
    record["sizes"] = {"nx": act.nx, "m": dyn.m, "nu": act.nu, "np": act.np}
    return record


def _builders(robot, mb, dyn, imp) -> dict:
    """The functions to build, in build order (later ones reuse cached earlier ones)."""
    foot = robot.feet[0].frame
    return {
        "rnea": lambda: mb.rnea,
        "mass_matrix": lambda: mb.crba,
        "forward_dynamics": lambda: mb.aba,
        "foot_jacobian": lambda: mb.frame_jacobian(foot),
        "foot_drift": lambda: mb.frame_drift(foot),
        "F_implicit": lambda: dyn.implicit,
        "f_explicit": lambda: dyn.explicit,
        "impact_implicit": lambda: imp.implicit,
        "impact_explicit": lambda: imp.explicit,
    }


def _build_functions(record: dict, builders: dict) -> dict:
    """Build each function, recording its build time [ms] and size."""
    fns = {}
    for name, build in builders.items():
        fn, ms = _timed_build(build)
        fns[name] = fn
        record["build_ms"][name] = ms
        record["size"][name] = _size(fn)
    return fns


def _print_tables(records: list[dict], robot_name: str, nq: int) -> None:
    names = list(records[0]["build_ms"])
    head = f"{'function':18s}" + "".join(
        f" | {r['backend'][:9] + '/' + r['actuation']:>15s}" for r in records
    )
    print(
        f"robot: {robot_name} (nq = {nq}); build [ms] / n_instructions "
        "(builds are incremental: later functions reuse cached ones)"
    )
    print(head)
    print("-" * len(head))
    for n in names:
        cells = "".join(
            f" | {r['build_ms'][n]:8.1f}/{r['size'][n]['n_instructions']:6d}" for r in records
        )
        print(f"{n:18s}{cells}")
    print("\nevaluation [us] per call (median, batched through Function.map)")
    print(head)
    print("-" * len(head))
    for n in records[0]["eval_us"]:
        print(f"{n:18s}" + "".join(f" | {r['eval_us'][n]:15.1f}" for r in records))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="write the figures as JSON to this file")
    ap.add_argument("--repeats", type=int, default=30, help="batched calls per timing")
    ap.add_argument("--seed", type=int, default=0)
    opts = ap.parse_args(argv)
    rng = np.random.default_rng(opts.seed)
    robot, robot_name = load_benchmark_robot()
    ok, reason = pinocchio_casadi_available()
    backends = ["builtin"] + (["pinocchio"] if ok else [])
    if not ok:
        print(f"pinocchio backend skipped: {reason}", file=sys.stderr)
    records = [bench(robot, b, k, opts.repeats, rng) for b in backends for k in ("rigid", "sea")]

    _print_tables(records, robot_name, robot.model.nq)
    if opts.out:
        payload = {
            "robot": robot_name,
            "python": platform.python_version(),
            "casadi": ca.__version__,
            "machine": platform.machine(),
            "records": records,
        }
        opts.out.parent.mkdir(parents=True, exist_ok=True)
        opts.out.write_text(json.dumps(payload, indent=2))
        print(f"\nwrote {opts.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
