"""The planners' candidate speed profiles along the ego route (:mod:`sim.planning.planner`).

Each candidate ramps from the last command to its target acceleration at the jerk limit,
then holds it; speed stays in ``[0, cap]``, where the cap is the cruise cap and, ahead of a
lower speed cap on a stretch of the route, the speed from which the ego still slows down to
it at the comfortable rate. The last candidate brakes at the emergency rate at once, uncapped.

Step ``i`` of a capped row is ``v_i = min(max(v_(i-1) + dv_i, 0), max(cap_i, v_(i-1) - cd dt))``
and ``s_i = s_(i-1) + dt (v_i + v_(i-1)) / 2``. Without stretches ahead the cap is one number
and every row is at most two clipped running sums (:func:`_one_cap_rows`: the same IEEE
additions in the same order, with numpy's choice between equal operands, so the same values
bit for bit as stepping the rule, in a fixed number of numpy calls for all rows).
"""

from __future__ import annotations

import math

import numpy as np

from sim.planning.config import PlannerConfig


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
    if math.isfinite(v0) and math.isfinite(a0) and math.isfinite(cruise):
        # under the cruise cap alone; exact with stretches too when none ever binds on
        # these profiles (the step rule then takes the same cap on every step)
        v = _one_cap_rows(acc * dt, v0, float(cruise), cd_dt)  # the emergency row included
        _running_positions(v, s, half_dt, slice(None))
        if not stretches or not _stretches_bind(v, s, stretches, cruise, half_len, dt, cd):
            return np.ascontiguousarray(v.T), np.ascontiguousarray(s.T)
    v = _stretch_rows(acc, dt, cd, v0, s, cruise, stretches, half_len)
    # emergency braking has no cap: v_i = max(0, v_(i-1) + dv_i); with dv <= 0 that is the
    # running sum clipped at 0 (the same additions, in the same order)
    if accels[-1] <= 0.0:
        np.maximum(np.cumsum(np.concatenate(([v0], acc[-1] * dt))), 0.0, out=v[:, -1])
    else:
        dv_e = acc[-1] * dt
        for i in range(1, n_t):
            v[i, -1] = max(0.0, v[i - 1, -1] + dv_e[i - 1])
    _running_positions(v, s, half_dt, slice(n_c - 1, None))  # the emergency row's own
    return np.ascontiguousarray(v.T), np.ascontiguousarray(s.T)


def _running_positions(v: np.ndarray, s: np.ndarray, half_dt: float, rows: slice) -> None:
    """Fill ``s[1:, rows]`` (``(T, C)``, metres; ``s[0]`` set) from the speeds ``v (T, C)``:
    ``s_i = s_(i-1) + dt (v_i + v_(i-1)) / 2`` is a running sum (the same additions in the
    same order as stepping it)."""
    s[1:, rows] = half_dt * (v[1:, rows] + v[:-1, rows])
    np.add.accumulate(s[:, rows], axis=0, out=s[:, rows])


def _stretches_bind(
    v: np.ndarray,
    s: np.ndarray,
    stretches: list[tuple[float, float, float]],
    cruise: float,
    half_len: float,
    dt: float,
    cd: float,
) -> bool:
    """Whether a stretch cap would be below ``cruise`` on any step of the capped rows of
    ``v, s (T, C)`` (the last row, emergency braking, has no cap): the caps of
    :func:`_stretch_rows`, element by element the same operations, on every step at once."""
    v_prev, s_prev = v[:-1, :-1], s[:-1, :-1]  # (T-1, C-1) where each step starts
    front = s_prev + (half_len + dt * v_prev)  # where each step ends
    cap: float | np.ndarray = cruise
    for s_start, s_end, cap2 in stretches:
        gap = np.maximum(0.0, s_start - front)
        reach = np.sqrt(cap2 + 2.0 * cd * gap)
        cap = np.where(front < s_end, np.minimum(cap, reach), cap)
    return not bool(np.all(cap == cruise))  # NaN: binds (the step rule decides)


def _one_cap_rows(dv: np.ndarray, v0: float, cap: float, cd_dt: float) -> np.ndarray:
    """``(T, C)`` speeds of every row under the one cap ``cap``; the last (emergency) row
    has no cap.

    ``dv``: ``(C, T-1)`` speed change per step. The rule ``v_i = min(max(v_(i-1) + dv_i,
    0), max(cap, v_(i-1) - cd dt))`` is, with ``0 <= v0 <= cap``, the running sum clipped to
    ``[0, cap]`` at every step (the upper bound is ``cap`` on every step). While the speed
    changes keep one sign, that is the running sum itself (``np.cumsum``: the same
    additions in the same order) clipped once: once at a bound it stays there. A jerk-limited
    ramp changes sign at most once, so each row is two such runs: the first up to ``j``,
    the second a running sum restarted from the clipped speed at ``j``. ``np.maximum(a, b)``
    is ``a if a > b else b`` and ``np.minimum(a, b)`` is ``a if a < b else b`` for non-NaN
    operands, as in the rule (signed zeros included). Rows that change sign more often, or
    ``v0`` outside ``[0, cap]``, are stepped in Python floats.
    """
    n_c, n = dv.shape
    bound = np.full((n_c, 1), cap)  # (C, 1) the rows' upper bounds
    bound[-1] = math.inf  # emergency braking: max(v_(i-1) + dv_i, 0) only
    if not (0.0 <= v0 <= cap and math.copysign(1.0, v0) > 0.0):
        return _float_rows(dv, v0, bound[:, 0].tolist(), cd_dt).T
    nonpos, nonneg = dv <= 0.0, dv >= 0.0
    # j: the length of the longest one-sign prefix of each row's speed changes
    j_down = np.where(nonpos.all(axis=1), n, nonpos.argmin(axis=1))
    j_up = np.where(nonneg.all(axis=1), n, nonneg.argmin(axis=1))
    j = np.maximum(j_down, j_up)[:, None]  # (C, 1)
    k = np.arange(n)  # index of dv_(k+1)
    rest = k >= j  # (C, T-1) the second run
    two_runs = ~(rest & ~nonneg).any(axis=1) | ~(rest & ~nonpos).any(axis=1)  # (C,)

    def clipped(run: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(run, 0.0), bound)

    seq = np.empty((n_c, n + 1))
    seq[:, 0] = v0
    seq[:, 1:] = dv
    first = clipped(np.add.accumulate(seq, axis=1))  # (C, T)
    seq[:, 0] = first[np.arange(n_c), j[:, 0]]  # the speed at j, where the second run starts
    seq[:, 1:] = np.where(rest, dv, 0.0)  # adding +0.0 to it leaves it as it is
    v = np.where(np.arange(n + 1) <= j, first, clipped(np.add.accumulate(seq, axis=1)))
    if not two_runs.all():
        other = np.flatnonzero(~two_runs)
        v[other] = _float_rows(dv[other], v0, bound[other, 0].tolist(), cd_dt)
    return v.T  # (T, C) view of a (C, T) array


def _float_rows(dv: np.ndarray, v0: float, bounds: list[float], cd_dt: float) -> np.ndarray:
    """``(R, T)`` the rule of :func:`_one_cap_rows` stepped in Python floats, row ``r``
    under the cap ``bounds[r]``; ``np.maximum(a, b)`` is ``a if a > b else b`` and
    ``np.minimum(a, b)`` is ``a if a < b else b`` for non-NaN operands."""
    v = np.empty((dv.shape[0], dv.shape[1] + 1))
    zero = 0.0
    for r, (row, cap) in enumerate(zip(dv.tolist(), bounds, strict=True)):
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
    return v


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
    one contiguous row. With finite numbers (the planner's every step) the same rule is
    stepped in Python floats instead (:func:`_stretch_rows_floats`)."""
    numbers = [v0, s[0, 0], cruise, half_len, dt, *(x for st in stretches for x in st)]
    no_nan = not any(math.isnan(x) for x in numbers) and not np.isnan(acc).any()
    if no_nan and cd >= 0.0 and all(cap2 >= 0.0 for _, _, cap2 in stretches):
        return _stretch_rows_floats(acc, dt, cd, v0, s, cruise, stretches, half_len)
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


def _stretch_rows_floats(
    acc: np.ndarray,
    dt: float,
    cd: float,
    v0: float,
    s: np.ndarray,
    cruise: float,
    stretches: list[tuple[float, float, float]],
    half_len: float,
) -> np.ndarray:
    """:func:`_stretch_rows` stepped row by row in Python floats: the same IEEE operations in
    the same order (a row of ~10 candidates made each step a dozen numpy calls on tiny
    arrays). Valid without NaN (no NaN operand, ``cd >= 0``, every ``cap2 >= 0``: the square
    root's argument is never negative), where ``np.maximum(a, b)`` is ``a if a > b else b``,
    ``np.minimum(a, b)`` is ``a if a < b else b`` (signed zeros included) and ``np.sqrt`` is
    ``math.sqrt`` (both correctly rounded)."""
    n_c, n_t = acc.shape[0], acc.shape[1] + 1
    v = np.empty((n_t, n_c))
    half_dt, cd_dt, two_cd, zero = 0.5 * dt, cd * dt, 2.0 * cd, 0.0
    sqrt = math.sqrt
    s_rows = s.T  # (C, T) view: each row is filled in place
    for r, row in enumerate((acc * dt).tolist()):
        x, p = v0, float(s[0, r])
        vs, ps = [x], [p]
        for d in row:
            cap = cruise
            for s_start, s_end, cap2 in stretches:
                front = p + (half_len + dt * x)  # where this step ends
                g = s_start - front
                gap = zero if zero > g else g  # np.maximum(0.0, s_start - front)
                reach = sqrt(cap2 + two_cd * gap)
                if front < s_end:
                    cap = cap if cap < reach else reach  # np.minimum(cap, reach)
            lower = x - cd_dt
            upper = cap if cap > lower else lower  # np.maximum(cap, v_prev - cd dt)
            y = x + d
            y = y if y > zero else zero  # np.maximum(v_prev + dv, 0)
            y = y if y < upper else upper  # np.minimum(..., upper)
            p = p + half_dt * (y + x)
            x = y
            vs.append(x)
            ps.append(p)
        v[:, r] = vs
        if stretches:
            s_rows[r] = ps
    return v
