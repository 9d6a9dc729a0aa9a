"""The yielding rule's helpers against their plain definitions."""

from __future__ import annotations

import numpy as np

from sim.yielding import widen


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
