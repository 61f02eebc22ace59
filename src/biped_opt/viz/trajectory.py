"""Trajectory helpers for playback: full cycles from a half cycle by symmetry, uniform resampling.

A half gait cycle of a symmetric gait is enough to describe the whole periodic motion: the second
half of a cycle is the first one with the legs swapped and the base moved forward by one step,

    q(t + T_h) = Pi q(t) + L e_x,

with Pi the left/right permutation of eq. (6) (``Symmetry.permutation_q()``), T_h the half period
[s], L the step length [m] and e_x the unit vector of the base x coordinate (q[0] by the planar
base convention of the design).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from biped_opt.viz._errors import VisualizationError

__all__ = ["check_trajectory", "extend_by_symmetry", "resample", "sample_at"]


def check_trajectory(times: np.ndarray, qs: np.ndarray, nq: int | None = None) -> tuple:
    """Validate and return ``(times, qs)`` as float arrays.

    Args:
        times: sample times [s], shape (N,), strictly increasing, N >= 2.
        qs: configurations, shape (N, nq).
        nq: expected configuration size, or None to accept any.
    """
    t = np.asarray(times, dtype=float)
    q = np.asarray(qs, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise VisualizationError(
            f"times must be a 1-D array of at least 2 samples [s]; got shape {t.shape}"
        )
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
        raise VisualizationError("times must be finite and strictly increasing [s]")
    if q.ndim != 2 or q.shape[0] != t.size:
        raise VisualizationError(
            f"qs must have shape (len(times), nq) = ({t.size}, nq); got {q.shape}"
        )
    if nq is not None and q.shape[1] != nq:
        raise VisualizationError(f"qs has {q.shape[1]} columns; the model has nq = {nq}")
    if not np.all(np.isfinite(q)):
        raise VisualizationError("qs contains NaN or infinite values")
    return t, q


def extend_by_symmetry(
    times: np.ndarray,
    qs: np.ndarray,
    permutation_q: np.ndarray,
    step_length: float,
    half_cycles: int,
    x_index: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Build ``half_cycles`` consecutive half cycles from one, by the gait symmetry.

    Half cycle k (k = 0 .. half_cycles-1) is ``q_k(t + k T_h) = Pi^k q(t) + k L e_x``, where
    T_h = times[-1] - times[0] [s], Pi = ``permutation_q`` and L = ``step_length`` [m] is added to
    coordinate ``x_index`` (the base x).  The first sample of every half cycle after the first
    is dropped, since for a periodic gait it equals the last sample of the previous one.

    Args:
        times: sample times of one half cycle [s], shape (N,), strictly increasing.
        qs: configurations, shape (N, nq).
        permutation_q: Pi, shape (nq, nq).
        step_length: L [m], distance the base advances over one half cycle.
        half_cycles: number of half cycles in the output (>= 1).
        x_index: index in q of the base x coordinate.

    Returns:
        ``(times_out, qs_out)`` with ``half_cycles * (N - 1) + 1`` samples.
    """
    t, q = check_trajectory(times, qs)
    nq = q.shape[1]
    perm = np.asarray(permutation_q, dtype=float)
    if perm.shape != (nq, nq):
        raise VisualizationError(
            f"permutation_q must have shape (nq, nq) = ({nq}, {nq}); got {perm.shape}"
        )
    if int(half_cycles) != half_cycles or half_cycles < 1:
        raise VisualizationError(f"half_cycles must be an integer >= 1; got {half_cycles!r}")
    if not 0 <= x_index < nq:
        raise VisualizationError(f"x_index must be in [0, {nq}); got {x_index}")
    if not np.isfinite(step_length):
        raise VisualizationError(f"step_length must be finite [m]; got {step_length!r}")
    half_period = t[-1] - t[0]
    out_t = [t]
    out_q = [q]
    current = q
    for k in range(1, int(half_cycles)):
        current = current @ perm.T  # row-wise Pi q
        shifted = current.copy()
        shifted[:, x_index] += k * step_length
        out_t.append(t[1:] + k * half_period)
        out_q.append(shifted[1:])
    return np.concatenate(out_t), np.vstack(out_q)


def resample(
    times: np.ndarray,
    qs: np.ndarray,
    fps: float,
    model: pin.Model | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Resample a trajectory at a fixed frame rate, from times[0] to times[-1] included.

    Between two samples the configuration is interpolated on the configuration space
    (``pinocchio.interpolate`` when ``model`` is given, which is linear for the prismatic and
    revolute joints of a planar robot; linear in every coordinate otherwise).

    Args:
        times: sample times [s], shape (N,).
        qs: configurations, shape (N, nq).
        fps: frame rate [1/s], > 0.
        model: optional Pinocchio model for interpolation on the configuration manifold.

    Returns:
        ``(frame_times, frame_qs)``; frame k is at ``times[0] + k / fps`` and the last frame is at
        ``times[-1]`` (the final interval may be shorter than 1/fps).
    """
    t, q = check_trajectory(times, qs, None if model is None else model.nq)
    if not (np.isfinite(fps) and fps > 0):
        raise VisualizationError(f"fps must be a positive frame rate [1/s]; got {fps!r}")
    duration = t[-1] - t[0]
    n_frames = int(np.floor(duration * fps + 1e-9)) + 1
    frame_t = t[0] + np.arange(n_frames) / fps
    if frame_t[-1] < t[-1] - 1e-9:
        frame_t = np.append(frame_t, t[-1])
    return frame_t, sample_at(t, q, frame_t, model)


def sample_at(
    times: np.ndarray, qs: np.ndarray, targets: np.ndarray, model: pin.Model | None = None
) -> np.ndarray:
    """Configurations at the instants ``targets`` [s] (within [times[0], times[-1]]).

    Interpolation between neighbouring samples as in ``resample``; shape (len(targets), nq).
    """
    t, q = check_trajectory(times, qs, None if model is None else model.nq)
    tt = np.asarray(targets, dtype=float).reshape(-1)
    span = 1e-9 * max(1.0, abs(t[-1]))
    if tt.size and (tt.min() < t[0] - span or tt.max() > t[-1] + span):
        raise VisualizationError(
            f"sample instants must lie in [{t[0]}, {t[-1]}] s; got [{tt.min()}, {tt.max()}]"
        )
    idx = np.clip(np.searchsorted(t, tt, side="right") - 1, 0, t.size - 2)
    u = np.clip((tt - t[idx]) / (t[idx + 1] - t[idx]), 0.0, 1.0)
    if model is None:
        return q[idx] + u[:, None] * (q[idx + 1] - q[idx])
    out = [pin.interpolate(model, q[i], q[i + 1], float(s)) for i, s in zip(idx, u, strict=True)]
    return np.array(out).reshape(tt.size, q.shape[1])
