"""Trajectory helpers of the hypotheses: straight-line futures at constant velocity, futures
continued beyond their horizon, and the heading along a trajectory (2 Hz frames, metres)."""

from __future__ import annotations

import functools

import numpy as np

from predictors.base import FRAME_DT_S, TF


def headings_along(xy: np.ndarray, heading0: np.ndarray) -> np.ndarray:
    """``(H, F)`` heading along each trajectory, the current heading where it barely moves.

    Frame ``i`` takes the direction of the last step before it that moved more than 0.2 m,
    else ``heading0``: a forward fill, done as an index selection (no arithmetic)."""
    step = xy[:, 1:] - xy[:, :-1]  # (H, F-1, 2), as np.diff
    moving = np.hypot(step[..., 0], step[..., 1]) > 0.2
    ang = np.arctan2(step[..., 1], step[..., 0])
    n_h, n_f = xy.shape[:2]
    vals = np.empty((n_h, n_f))
    vals[:, 0] = heading0
    vals[:, 1:] = ang
    src = np.zeros((n_h, n_f), dtype=np.intp)
    src[:, 1:] = moving * np.arange(1, n_f)  # column of vals each step offers (0: none)
    np.maximum.accumulate(src, axis=1, out=src)  # the last moving step so far
    return vals[np.arange(n_h)[:, None], src]


def constant_velocity(
    xy: np.ndarray, heading: np.ndarray, speed: np.ndarray, frames: int = TF
) -> np.ndarray:
    """``(A, frames + 1, 2)`` straight-line futures at constant speed at ``0, FRAME_DT_S, ...
    frames * FRAME_DT_S`` seconds (``xy (A, 2)`` metres, ``heading (A,)`` radians, ``speed
    (A,)`` m/s)."""
    vel = np.empty((heading.shape[0], 2))  # (A, 2) m/s
    vel[:, 0] = np.cos(heading) * speed
    vel[:, 1] = np.sin(heading) * speed
    return xy[:, None, :] + vel[:, None, :] * _frame_times(frames)


@functools.cache
def _frame_times(frames: int) -> np.ndarray:
    """``(frames + 1, 1)`` seconds of the 2 Hz frames from now (read-only, built once)."""
    times = (np.arange(frames + 1) * FRAME_DT_S)[:, None]
    times.setflags(write=False)
    return times


@functools.lru_cache(maxsize=16)
def _fine_grid(end_s: float, num: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.linspace(0, end_s, num)`` and its ``np.diff`` (read-only; :func:`extend` asks for
    the same few grids every step, and building one cost more than using it)."""
    fine = np.linspace(0.0, end_s, num)
    step = np.diff(fine)
    fine.setflags(write=False)
    step.setflags(write=False)
    return fine, step


def extend(
    xy: np.ndarray, horizon_s: float, dt_s: float = FRAME_DT_S, max_speed_mps: float = 20.0
) -> np.ndarray:
    """``(H, F', 2)``: trajectories ``xy (H, F, 2)`` sampled every ``dt_s`` from now, continued
    up to ``horizon_s`` (``F' = horizon_s / dt_s + 1``) along the direction of their last step
    with the speed and acceleration of their last two steps, the speed kept in ``[0,
    max_speed_mps]``: an agent predicted to brake comes to a stop (it does not creep on into
    the junction), one predicted to accelerate does so up to the cap."""
    n_h, n_f = xy.shape[:2]
    n_out = max(n_f, int(round(horizon_s / dt_s)) + 1)
    out = np.empty((n_h, n_out, 2))
    out[:, :n_f] = xy
    if n_out > n_f and n_f >= 2:
        step = xy[:, -1] - xy[:, -2]  # (H, 2)
        length = np.hypot(step[:, 0], step[:, 1])
        v_step = length / dt_s  # the last step's mean speed, half a step before its end
        prev = xy[:, -2] - xy[:, -3] if n_f >= 3 else step
        a = (v_step - np.hypot(prev[:, 0], prev[:, 1]) / dt_s) / dt_s  # (H,) m/s^2
        v = np.maximum(v_step + 0.5 * a * dt_s, 0.0)  # the speed at the last frame
        unit = np.where(length[:, None] > 1e-9, step / np.maximum(length, 1e-9)[:, None], 0.0)
        n_e = n_out - n_f  # frames added, at dt_s, 2 dt_s, ... past the last one
        # distance covered under v + a t, clamped to [0, max]: integrate on a fine grid (in
        # place, the same operations as the plain expressions)
        fine, fine_dt = _fine_grid(float(n_e * dt_s), 8 * n_e + 1)
        speed = a[:, None] * fine[None]  # (H, 8 E + 1)
        speed += v[:, None]
        np.maximum(speed, 0.0, out=speed)
        np.minimum(speed, max(max_speed_mps, 0.0), out=speed)
        dist = speed[:, 1:] + speed[:, :-1]  # trapezoids, then their running sum
        dist *= 0.5
        dist *= fine_dt
        np.cumsum(dist, axis=1, out=dist)
        covered = dist[:, 8 * np.arange(1, n_e + 1) - 1]  # (H, E) at the frame times
        ext = covered[..., None] * unit[:, None, :]
        ext += xy[:, -1:, :]
        out[:, n_f:] = ext
    elif n_out > n_f:
        out[:, n_f:] = xy[:, -1:, :]
    return out
