"""The planners' candidate speed profiles along the ego route (:mod:`sim.planning`).

Each candidate ramps from the last command to its target acceleration at the jerk limit,
then holds it; speed stays in ``[0, cap]``, where the cap is the cruise cap and, ahead of a
lower speed cap on a stretch of the route, the speed from which the ego still slows down to
it at the comfortable rate. The last candidate brakes at the emergency rate at once, uncapped.

Step ``i`` of a capped row is ``v_i = min(max(v_(i-1) + dv_i, 0), max(cap_i, v_(i-1) - cd dt))``
and ``s_i = s_(i-1) + dt (v_i + v_(i-1)) / 2``. Without stretches ahead the cap is one number
and the rows are stepped in Python floats (the same IEEE operations in the same order as
numpy's, with numpy's choice between equal operands, so the same values bit for bit, at a
fraction of the per-step numpy call overhead).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from sim.planning import PlannerConfig


def speed_profiles(
    config: PlannerConfig,
    accels: np.ndarray,
    n_t: int,
    last_accel: float,
    s0: float,
    v0: float,
    caps: list[tuple[float, float, float]],
    half_len: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Speed (m/s) and centre arc length (m) ``(C, T)`` of every candidate.

    Args:
        config: the planner's numbers (``dt_s``, comfort deceleration, jerk limit, cruise).
        accels: ``(C,)`` target accelerations, m/s^2; the last one is emergency braking.
        n_t: ``T``, plan grid points (``0, dt, ..., horizon``).
        last_accel: the previous command, m/s^2 (where the ramps start).
        s0, v0: the ego's centre arc length (m) and speed (m/s) now.
        caps: ``(s_start, s_end, cap_mps)`` speed caps on stretches of the route (front
            bumper inside the stretch); ``(-inf, inf, cap)`` caps the whole route.
        half_len: half the ego's length, metres.
    """
    c = config
    dt, cd = c.dt_s, c.comfort_decel_mps2
    n_c = accels.size
    # caps over the whole route are constants; only stretches depend on the position
    cruise = c.target_speed_mps
    stretches = []
    for s_start, s_end, cap_z in caps:
        if s_start == -np.inf and s_end == np.inf:
            cruise = min(cruise, cap_z)
        else:
            stretches.append((s_start, s_end, cap_z * cap_z))
    # Stretches that act the same on every step are settled here (exact): one the front
    # bumper is past, or so far ahead that its reach speed stays above the cruise cap,
    # never binds; one the front bumper is inside over the whole horizon is a constant
    # cap. The speed stays in [0, max(v0, cruise)], so the front bumper stays in
    # [front0, front_max].
    front0 = s0 + half_len
    front_max = front0 + (n_t + 1) * dt * max(v0, cruise) + 1.0
    ahead = []
    for lo, hi, cap2 in stretches:
        if front0 >= hi or lo - front_max >= (cruise * cruise - cap2) / (2.0 * cd) + 1.0:
            continue
        if front0 >= lo and front_max < hi:  # gap 0 all along: reach = sqrt(cap2)
            cruise = min(cruise, math.sqrt(cap2))  # cap2 >= 0: cap2 + 0.0 is cap2
            continue
        ahead.append((lo, hi, cap2))
    stretches = ahead
    # jerk-limited ramp from the last command to each target, in closed form (C, T-1)
    steps = np.arange(1, n_t) * (c.jerk_max_mps3 * dt)
    a0 = last_accel
    acc = a0 + np.clip((accels - a0)[:, None], -steps[None], steps[None])
    acc[-1] = accels[-1]  # emergency braking is not jerk limited
    half_dt, cd_dt = 0.5 * dt, cd * dt
    s = np.empty((n_t, n_c))
    s[0] = s0
    if not stretches and math.isfinite(v0) and math.isfinite(a0) and math.isfinite(cruise):
        v = _scalar_cap_rows(acc * dt, v0, float(cruise), cd_dt, accels[-1] <= 0.0)
    else:
        v = _stretch_rows(acc, dt, cd, v0, s, cruise, stretches, half_len)
    # emergency braking has no cap: v_i = max(0, v_(i-1) + dv_i); with dv <= 0 that is
    # the running sum clipped at 0 (the same additions, in the same order)
    if accels[-1] <= 0.0:
        np.maximum(np.cumsum(np.concatenate(([v0], acc[-1] * dt))), 0.0, out=v[:, -1])
    else:
        dv_e = acc[-1] * dt
        for i in range(1, n_t):
            v[i, -1] = max(0.0, v[i - 1, -1] + dv_e[i - 1])
    # s_i = s_(i-1) + dt (v_i + v_(i-1)) / 2 is a running sum (the same additions in the
    # same order): of every row without stretches, else of the emergency row's own speeds
    rows = slice(None) if not stretches else slice(n_c - 1, None)
    s[1:, rows] = half_dt * (v[1:, rows] + v[:-1, rows])
    s[:, rows] = np.cumsum(s[:, rows], axis=0)
    return np.ascontiguousarray(v.T), np.ascontiguousarray(s.T)


def _scalar_cap_rows(
    dv: np.ndarray, v0: float, cap: float, cd_dt: float, skip_last: bool
) -> np.ndarray:
    """``(T, C)`` speeds of the capped rows under the one cap ``cap``.

    ``dv``: ``(C, T-1)`` speed change per step. ``np.maximum(a, b)`` is ``a if a > b else
    b`` and ``np.minimum(a, b)`` is ``a if a < b else b`` for non-NaN operands (the second
    one when equal, which matters for signed zeros), written out so in the float loop.
    With ``0 <= v0 <= cap`` the upper bound is ``cap`` on every step, and a row whose speed
    changes all have one sign is its running sum (``np.cumsum``: the same additions in the
    same order) clipped at the one bound it can reach (once there it stays); the other rows
    are stepped in floats. ``skip_last``: the last (emergency) row is overwritten by the
    caller; it is left at ``v0``.
    """
    n_c, n_steps = dv.shape
    rows = n_c - 1 if skip_last else n_c
    v = np.empty((n_c, n_steps + 1))
    v[:, 0] = v0
    v[rows:] = v0
    loop_rows = range(rows)
    if 0.0 <= v0 <= cap and math.copysign(1.0, v0) > 0.0:
        up = np.all(dv[:rows] >= 0.0, axis=1)
        down = np.all(dv[:rows] <= 0.0, axis=1) & ~up
        for one_sign, bound in ((up, np.minimum), (down, np.maximum)):
            if one_sign.any():
                run = np.cumsum(np.concatenate([v[:rows][one_sign, :1], dv[:rows][one_sign]], 1), 1)
                v[:rows][one_sign] = bound(run, cap if bound is np.minimum else 0.0)
        loop_rows = np.flatnonzero(~(up | down)).tolist()
    zero = 0.0
    for r, row in zip(loop_rows, dv[loop_rows].tolist(), strict=True):
        x = v0
        vs = [x]
        for d in row:
            lower = x - cd_dt
            upper = cap if cap > lower else lower  # np.maximum(cap, v_prev - cd dt)
            y = x + d
            y = y if y > zero else zero  # np.maximum(v_prev + dv, 0)
            x = y if y < upper else upper  # np.minimum(..., upper)
            vs.append(x)
        v[r] = vs
    return v.T  # (T, C) view of a (C, T) array


def _stretch_rows(
    acc: np.ndarray,
    dt: float,
    cd: float,
    v0: float,
    s: np.ndarray,
    cruise: float,
    stretches: list[tuple[float, float, float]],
    half_len: float,
) -> np.ndarray:
    """``(T, C)`` speeds of every row with stretch caps ahead; fills ``s (T, C)`` as it goes
    (the caps need the position of every step). Time-major rows, so that each step works on
    one contiguous row."""
    n_c, n_t = acc.shape[0], acc.shape[1] + 1
    dv = np.ascontiguousarray((acc * dt).T)  # (T-1, C)
    v = np.empty((n_t, n_c))
    v[0] = v0
    half_dt, cd_dt = 0.5 * dt, cd * dt
    for i in range(1, n_t):
        v_prev = v[i - 1]
        cap: float | np.ndarray = cruise
        for s_start, s_end, cap2 in stretches:
            front = s[i - 1] + (half_len + dt * v_prev)  # where this step ends
            gap = np.maximum(0.0, s_start - front)
            reach = np.sqrt(cap2 + 2.0 * cd * gap)
            cap = np.where(front < s_end, np.minimum(cap, reach), cap)
        upper = np.maximum(cap, v_prev - cd_dt)
        np.minimum(np.maximum(v_prev + dv[i - 1], 0.0), upper, out=v[i])
        if stretches:
            s[i] = s[i - 1] + half_dt * (v[i] + v_prev)
    return v
