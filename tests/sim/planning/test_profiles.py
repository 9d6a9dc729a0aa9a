"""Candidate speed profiles: the fast paths equal the rule stepped one step at a time."""

from __future__ import annotations

import numpy as np

from sim.planning.profiles import _one_cap_rows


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
