"""Stride parameters of a half gait cycle from the forward speed (paper eq. (14)).

The step length is tied to the speed by the law ``sigma = alpha * v_hat**beta`` where
``sigma = L / l`` is the step length normalised by the leg length and
``v_hat = L / (T_h * sqrt(l / g))`` is the normalised forward speed, read with L normalised by l
and T_h by sqrt(l/g) so that it is dimensionless (the paper's formula as printed is not).  With the
dimensional speed ``v = L / T_h`` [m/s] this gives ``v_hat = v / sqrt(g * l)`` (a Froude speed),
hence ``L`` and ``T_h`` directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from biped_opt.errors import ProblemDefinitionError
from biped_opt.model.planar import GRAVITY
from biped_opt.vocabulary import Gait

STRIDE_LAW = {Gait.WALK: (1.0, 0.42), Gait.RUN: (1.06, 0.37)}
"""(alpha, beta) of eq. (14): walking after the paper's [31], running fitted to its [32]."""


@dataclass(frozen=True)
class Stride:
    """Stride of one half cycle.

    Attributes:
        gait: walking or running (the name of a user-defined gait schedule otherwise).
        speed: mean forward speed v [m/s].
        clearance: minimum swing-foot height f_h [m].
        leg_length: leg length l used for normalisation [m].
        step_length: step length L [m].
        half_period: duration of the half cycle T_h [s].
    """

    gait: Gait | str
    speed: float
    clearance: float
    leg_length: float
    step_length: float
    half_period: float

    @property
    def normalised_speed(self) -> float:
        """Normalised speed v_hat = (L / l) / (T_h / sqrt(l/g)) [-] (eq. (14))."""
        return (self.step_length / self.leg_length) / (
            self.half_period / math.sqrt(self.leg_length / GRAVITY)
        )


def stride_from_speed(
    gait: Gait | str, speed: float, clearance: float, leg_length: float
) -> Stride:
    """Step length and half period for a forward speed by the stride law of eq. (14).

    Args:
        gait: ``"walk"`` or ``"run"``.
        speed: forward speed v [m/s], > 0.
        clearance: swing-foot clearance f_h [m], >= 0.
        leg_length: leg length l [m], > 0.
    """
    try:
        gait = Gait(gait)
    except ValueError:
        valid = ", ".join(g.value for g in Gait)
        raise ProblemDefinitionError(f"unknown gait {gait!r}; valid gaits: {valid}") from None
    return stride_from_law(gait, STRIDE_LAW[gait], speed, clearance, leg_length)


def stride_from_law(
    gait: Gait | str,
    law: tuple[float, float],
    speed: float,
    clearance: float,
    leg_length: float,
) -> Stride:
    """Step length and half period for a forward speed by a stride law ``(alpha, beta)`` of
    eq. (14): ``L / l = alpha * v_hat**beta`` with ``v_hat = v / sqrt(g l)``.

    Args:
        gait: the gait's name (kept in the stride).
        law: (alpha, beta) [-].
        speed: forward speed v [m/s], > 0.
        clearance: swing-foot clearance f_h [m], >= 0.
        leg_length: leg length l [m], > 0.
    """
    if not (math.isfinite(speed) and speed > 0):
        raise ProblemDefinitionError(f"speed must be a positive number of m/s, got {speed!r}")
    if not (math.isfinite(clearance) and clearance >= 0):
        raise ProblemDefinitionError(f"clearance must be >= 0 m, got {clearance!r}")
    if not (math.isfinite(leg_length) and leg_length > 0):
        raise ProblemDefinitionError(f"leg length must be > 0 m, got {leg_length!r}")
    alpha, beta = law
    v_hat = speed / math.sqrt(GRAVITY * leg_length)
    step = leg_length * alpha * v_hat**beta
    return Stride(
        gait=gait,
        speed=float(speed),
        clearance=float(clearance),
        leg_length=float(leg_length),
        step_length=step,
        half_period=step / speed,
    )
