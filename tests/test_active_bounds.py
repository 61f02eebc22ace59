"""Which bounds of a solved gait count as active (`biped_opt.gaits.bounds`)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from biped_opt.gaits.bounds import ACTIVE_MULTIPLIER, NEAR_TOLERANCE, _scalar_bound


def _bound(value: float, lo: float, hi: float, lam: float) -> dict:
    nlp = SimpleNamespace(lbx=np.array([lo]), ubx=np.array([hi]))
    return _scalar_bound(nlp, np.array([value]), np.array([lam]), 0)


def test_a_stiffness_cap_the_optimum_presses_on_is_active():
    # a soft run at 0.25 m/s on its default mesh: the three stiffness parameters 1e-5 to 6e-5
    # below their mesh caps, with multipliers 1.5e-3 to 1.2e-2 (cost per N m/rad)
    hip = _bound(5.02602236820404, 1.0, 5.026084457618743, 0.0014628743073860319)
    knee = _bound(4.561245165393995, 1.0, 4.561252444002733, 0.012412144122196335)
    ankle = _bound(2.0119905909906413, 1.0, 2.0120032738092437, 0.007156139179648188)
    assert [b["active"] for b in (hip, knee, ankle)] == ["upper"] * 3


@pytest.mark.parametrize(
    ("value", "lam", "active"),
    [
        (5.0 - 1e-6, 0.0, "upper"),  # on the bound by distance alone
        (1.0 + 1e-6, 0.0, "lower"),
        (4.0, 1e-9, None),  # inside, barrier-sized multiplier
        (5.0 - 1e-5, 1e-10, None),  # near the bound but nothing presses on it
        (5.0 - 1e-5, -1e-3, None),  # a multiplier of the other side
        (1.0 + 1e-5, -1e-3, "lower"),
        (5.0 - 1e-5, 10 * ACTIVE_MULTIPLIER, "upper"),
        (5.0 - 2 * NEAR_TOLERANCE * 6.0, 1e-2, None),  # too far to sit on it
    ],
)
def test_distance_and_multiplier_decide_the_side(value, lam, active):
    assert _bound(value, 1.0, 5.0, lam)["active"] == active
