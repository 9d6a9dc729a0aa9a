"""The yielding rule's helpers against their plain definitions."""

from __future__ import annotations

import numpy as np

from sim.planning.yielding import widen, zone_arrays
from sim.types import ConflictZone


def test_widen_equals_the_shifted_copies():
    rng = np.random.default_rng(4)
    for _ in range(500):
        n_z, n_t, k = int(rng.integers(1, 4)), int(rng.integers(1, 40)), int(rng.integers(0, 45))
        hit = rng.random((n_z, n_t)) < rng.uniform(0.0, 0.3)
        want = hit.copy()
        for shift in range(1, k + 1):
            want[:, shift:] |= hit[:, :-shift]
            want[:, :-shift] |= hit[:, shift:]
        np.testing.assert_array_equal(widen(hit, k), want)


def test_zone_arrays_follow_the_zones():
    a = (ConflictZone(center=np.array([1.0, 2.0]), radius_m=3.0, ego_s_m=40.0, movement="x"),)
    b = (ConflictZone(center=np.array([5.0, -1.0]), radius_m=2.0, ego_s_m=70.0, movement="y"),)
    for zones in (a, b, a):
        lo, hi, cx, cy, radius = zone_arrays(zones)
        z = zones[0]
        assert (lo[0], hi[0]) == (z.ego_s_m - z.radius_m, z.ego_s_m + z.radius_m)
        assert (cx[0], cy[0], radius[0]) == (z.center[0], z.center[1], z.radius_m)
