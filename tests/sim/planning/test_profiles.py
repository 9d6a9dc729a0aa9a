"""Candidate speed profiles: the fast paths equal the rule stepped one step at a time."""

from __future__ import annotations

import numpy as np

from sim.planning.profiles import _one_cap_rows, _stretch_rows


def _stepped_rows(dv: np.ndarray, v0: float, cap: float, cd_dt: float) -> np.ndarray:
    """``(T, C)`` the capped rule stepped with numpy, the last row uncapped."""
    v = np.empty((dv.shape[0], dv.shape[1] + 1))
    v[:, 0] = v0
    bound = np.full(dv.shape[0], cap)
    bound[-1] = np.inf
    for i in range(dv.shape[1]):
        upper = np.maximum(bound, v[:, i] - cd_dt)
        v[:, i + 1] = np.minimum(np.maximum(v[:, i] + dv[:, i], 0.0), upper)
    return v.T


def test_one_cap_rows_equal_the_stepped_rule_for_any_speed_changes():
    """Two clipped running sums per row where the speed changes flip sign at most once;
    rows flipping more often, and speeds above the cap, take the float path."""
    rng = np.random.default_rng(21)
    for _ in range(400):
        n_c, n = int(rng.integers(1, 12)), int(rng.integers(1, 31))
        kind = rng.integers(0, 3)
        dv = rng.normal(scale=0.3, size=(n_c, n))
        if kind == 0:  # monotone ramps, as the jerk limit makes them
            dv = np.sort(dv, axis=1) * rng.choice([-1.0, 1.0], size=(n_c, 1))
        elif kind == 1:  # exact zeros and signed zeros among them
            dv[rng.random(dv.shape) < 0.3] = rng.choice([0.0, -0.0])
        cap = float(rng.choice([0.0, rng.uniform(0.5, 15.0)]))
        v0 = float(rng.choice([0.0, cap, rng.uniform(0.0, cap + 1e-9), cap + 2.0]))
        got = _one_cap_rows(dv, v0, cap, 0.3)
        want = _stepped_rows(dv, v0, cap, 0.3)
        assert got.tobytes() == np.ascontiguousarray(want).tobytes()


def _stepped_stretch_rows(acc, dt, cd, v0, s, cruise, stretches, half_len):
    """``(T, C)`` the stretch-capped rule stepped with numpy over all rows at once (fills
    ``s (T, C)``): the reference for the float path."""
    n_c, n_t = acc.shape[0], acc.shape[1] + 1
    dv = np.ascontiguousarray((acc * dt).T)
    v = np.empty((n_t, n_c))
    v[0] = v0
    for i in range(1, n_t):
        v_prev = v[i - 1]
        cap = cruise
        for s_start, s_end, cap2 in stretches:
            front = s[i - 1] + (half_len + dt * v_prev)
            gap = np.maximum(0.0, s_start - front)
            reach = np.sqrt(cap2 + 2.0 * cd * gap)
            cap = np.where(front < s_end, np.minimum(cap, reach), cap)
        upper = np.maximum(cap, v_prev - cd * dt)
        np.minimum(np.maximum(v_prev + dv[i - 1], 0.0), upper, out=v[i])
        if stretches:
            s[i] = s[i - 1] + 0.5 * dt * (v[i] + v_prev)
    return v


def test_stretch_rows_in_floats_equal_the_rule_stepped_with_numpy():
    """The planner's stretch caps (the fallback's junction creep speed) stepped in Python
    floats give the numpy rule's speeds and positions bit for bit: stretches ahead, around
    and behind the ego, infinite ends, zero caps and speeds, signed zeros in the ramps."""
    rng = np.random.default_rng(5)
    for _ in range(300):
        n_c, n = int(rng.integers(1, 12)), int(rng.integers(1, 31))
        acc = rng.normal(scale=2.0, size=(n_c, n))
        acc[rng.random(acc.shape) < 0.2] = rng.choice([0.0, -0.0])
        s0 = float(rng.uniform(-20.0, 80.0))
        v0 = float(rng.choice([0.0, rng.uniform(0.0, 14.0)]))
        cruise = float(rng.choice([0.0, rng.uniform(1.0, 14.0)]))
        stretches = []
        for _ in range(int(rng.integers(1, 3))):
            lo = float(rng.choice([-np.inf, rng.uniform(-10.0, 90.0)]))
            hi = float(rng.choice([np.inf, lo + rng.uniform(0.0, 40.0)]))
            cap = float(rng.choice([0.0, rng.uniform(0.5, 8.0)]))
            stretches.append((lo, hi, cap * cap))
        s_got = np.empty((n + 1, n_c))
        s_got[0] = s0
        s_want = s_got.copy()
        args = (0.1, 2.0, v0)
        got = _stretch_rows(acc, *args, s_got, cruise, stretches, 2.4)
        want = _stepped_stretch_rows(acc, *args, s_want, cruise, stretches, 2.4)
        assert got.tobytes() == want.tobytes()
        assert s_got.tobytes() == s_want.tobytes()


def test_stretch_rows_with_nan_keep_numpy_semantics():
    """A NaN speed takes the numpy path: NaN propagates as np.maximum makes it."""
    acc = np.zeros((3, 5))
    s = np.zeros((6, 3))
    v = _stretch_rows(acc, 0.1, 2.0, float("nan"), s, 10.0, [(5.0, 20.0, 4.0)], 2.4)
    assert np.isnan(v[1:]).all()
