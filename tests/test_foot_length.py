"""The foot-length option (GaitOptions.foot_length_scale): centre-of-pressure range and
clearance points scale with it, checked against numeric Pinocchio kinematics."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.constraints import GaitSymbols, foot_offsets
from biped_opt.gaits.options import GaitOptions
from biped_opt.model import load_robot
from biped_opt.vocabulary import Actuation


@pytest.fixture(scope="module")
def robot():
    return load_robot("softlegs")


@pytest.mark.parametrize("value", [0.0, -1.0, float("inf"), float("nan")])
def test_invalid_scales_are_refused(value):
    with pytest.raises(ProblemDefinitionError, match="foot_length_scale must be"):
        GaitOptions(foot_length_scale=value)


def test_cop_range_scales(robot):
    foot = robot.feet[0]
    heel, toe = foot_offsets(robot, foot)
    assert heel < 0 < toe
    assert foot_offsets(robot, foot, 1.3) == pytest.approx((1.3 * heel, 1.3 * toe), abs=1e-15)


@pytest.mark.parametrize("scale", [0.8, 1.0, 1.25])
def test_clearance_points_scale_about_the_sole_frame(robot, scale):
    """Height of each contact point = z_sole + s (z_point - z_sole), at seeded random states."""
    b = GaitSymbols(robot, Actuation.RIGID, GaitOptions(foot_length_scale=scale))
    model = robot.model
    data = model.createData()
    rng = np.random.default_rng(7)
    for foot in robot.feet:
        heights = ca.Function("h", [b.x], [b.foot_low_points(foot)])
        for _ in range(3):
            q = robot.q_reference() + 0.3 * rng.standard_normal(model.nq)
            x = np.concatenate([q, np.zeros(b.nx - model.nq)])
            pin.framesForwardKinematics(model, data, q)
            z_sole = data.oMf[model.getFrameId(foot.frame)].translation[2]
            want = [
                z_sole + scale * (data.oMf[model.getFrameId(f)].translation[2] - z_sole)
                for f in foot.contact_frames
            ]
            np.testing.assert_allclose(np.ravel(heights(x)), want, atol=1e-12)
