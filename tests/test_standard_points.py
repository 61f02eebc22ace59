"""The four standard points (walk and run, rigid and soft; 0.4 m/s, f_h 0.01 m, default options):
each converges and verifies, and converges to the same optimum from a slightly perturbed start.

Which IPOPT path a solve takes can hinge on round-off (another backend, another BLAS thread
count); a method that converges only on one path is not robust.  Here every problem the solve
builds (the rigid seed of a soft gait too) gets its initial guess multiplied entrywise by
``1 + 1e-6 n`` with n standard normal from a fixed seed; the solve must end optimal, with a
cost within 1e-4 relative of the unperturbed solve (another local optimum would differ by far
more) and a verified gait.  The soft run gets there through the fatrop attempts of its stages
(the adaptive IPOPT attempt of the fixed-k stage stalls or ends acceptable on every path seen);
which attempts a stage needs depends on round-off, the optimum does not.  CI runs this module
with both symbolic backends.  The module solves each point once unperturbed and shares it among
its tests; it runs first on a worker of the suite (``conftest.py``).
"""

from __future__ import annotations

import numpy as np
import pytest

from biped_opt.gaits import solve as gait_solve
from biped_opt.gaits.builder import GaitOptions, build_gait
from biped_opt.model import load_robot
from biped_opt.results.verification import DRIFT_LIMIT
from biped_opt.vocabulary import Status

pytestmark = pytest.mark.slow

PERTURBATION = 1e-6
"""Relative size of the perturbation of the initial guess [-]."""


@pytest.fixture(scope="module")
def robot():
    return load_robot("softlegs")


def _solve(robot, gait, actuation, seed=None, monkeypatch=None):
    if seed is not None:
        rng = np.random.default_rng(seed)

        def perturbed_build(*args, **kwargs):
            problem = build_gait(*args, **kwargs)
            g = problem.nlp.guess
            g *= 1.0 + PERTURBATION * rng.standard_normal(g.shape)
            return problem

        monkeypatch.setattr(gait_solve, "build_gait", perturbed_build)
    problem = gait_solve.build_gait(robot, gait, actuation, 0.4, 0.01)
    return gait_solve.solve(problem)


@pytest.fixture(scope="module")
def unperturbed(robot):
    points = (("walk", "rigid"), ("walk", "soft"), ("run", "rigid"), ("run", "soft"))
    return {point: _solve(robot, *point) for point in points}


def test_soft_run_converges_and_is_dynamically_consistent(unperturbed):
    from biped_opt.gaits.verify import CONSISTENT_DRIFT

    r = unperturbed["run", "soft"]
    assert r.success, (r.status, r.meta["stages"])
    assert r.meta["verification"]["resim_drift_local"] < CONSISTENT_DRIFT
    # a flight phase exists: the first phase has no contact and a positive duration
    assert r.meta["phases"][0]["contacts"] == [] and r.meta["switch_time"] > 0


def test_default_soft_walk_converges_and_is_dynamically_consistent(unperturbed):
    from biped_opt.gaits.verify import CONSISTENT_DRIFT

    r = unperturbed["walk", "soft"]
    assert (r.meta["gait"], r.meta["actuation"], r.meta["speed"]) == ("walk", "soft", 0.4)
    assert r.success, (r.status, r.meta["stages"])
    # the modelling choices the paper leaves open are written down with the gait
    assert r.meta["model"] == {
        "rotor_inertia": "link",
        "velocity_limit": None,
        "min_phase_fraction": 0.08,
        "spring_resolution": 1e-3,
    }
    v = r.meta["verification"]
    # re-simulated with numeric Pinocchio interval by interval: the springs' modes are resolved
    assert v["resim_drift_local"] < CONSISTENT_DRIFT
    k = r.meta["stiffness"]
    for joint in ("hip", "knee", "ankle"):
        assert k[f"left_{joint}"] == k[f"right_{joint}"] > 0  # tied across the legs
    lo, hi = GaitOptions().stiffness_bounds
    assert all(lo * 0.5 - 1e-9 <= val <= hi for val in k.values())
    # the switching time was optimised: at a bound with the gradient pointing out, or stationary
    g = r.meta["switch_time_gradient"]
    assert g is not None and np.isfinite(g)
    result = [st for st in r.meta["stages"] if st["stage"] == "switch time result"][-1]
    t_s, (t_lo, t_hi) = result["switch_time"], result["bounds"]
    at_bound = (t_s >= t_hi - 1e-9 and g <= 0) or (t_s <= t_lo + 1e-9 and g >= 0)
    assert at_bound or abs(g) * (t_hi - t_lo) <= 1e-4 * r.cot


def test_soft_walk_is_cheaper_than_rigid_at_the_same_point(unperturbed):
    rigid, soft = unperturbed["walk", "rigid"], unperturbed["walk", "soft"]
    assert rigid.success and soft.success
    assert soft.cot <= rigid.cot


@pytest.mark.parametrize(
    ("gait", "actuation", "seed"),
    [
        ("walk", "rigid", 11),
        ("walk", "rigid", 12),
        ("walk", "soft", 21),
        ("walk", "soft", 22),
        ("run", "rigid", 31),
        ("run", "soft", 41),
        ("run", "soft", 42),
    ],
)
def test_converges_from_a_perturbed_start(robot, unperturbed, gait, actuation, seed, monkeypatch):
    ref = unperturbed[gait, actuation]
    assert ref.status is Status.OPTIMAL, ref.meta["stages"]
    r = _solve(robot, gait, actuation, seed, monkeypatch)
    assert r.status is Status.OPTIMAL, r.meta["stages"]
    assert r.solution.cost == pytest.approx(ref.solution.cost, rel=1e-4)
    assert r.verification is not None and r.verification.resim_drift_local <= DRIFT_LIMIT
    assert r.verification.loops_closed
