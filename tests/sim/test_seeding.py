"""The one seeding rule: each stream of an episode from its seed, the closed loop's draws kept."""

from __future__ import annotations

import numpy as np
import pytest

from sim.gating.policies import RandomFallback
from sim.seeding import STREAM_KEYS, episode_rng, world_seed


def test_streams_reproduce_the_loops_draws_and_are_independent():
    for seed in (0, 3, 2**31 + 5):
        # the closed loop's sensing and random-policy draws before the rule was written down
        sensing = episode_rng(seed, "sensing").standard_normal(8)
        np.testing.assert_array_equal(sensing, np.random.default_rng(seed).standard_normal(8))
        coin = episode_rng(seed, "random_policy").random(8)
        np.testing.assert_array_equal(coin, np.random.default_rng([seed, 0x5EED]).random(8))
        assert not np.array_equal(
            episode_rng(seed, "sensing").random(8), episode_rng(seed, "random_policy").random(8)
        )
        assert world_seed(seed) == seed
    assert len(set(STREAM_KEYS.values())) == len(STREAM_KEYS)
    with pytest.raises(KeyError, match="unknown random stream"):
        episode_rng(0, "nope")


def test_random_policy_draws_from_its_stream():
    pol = RandomFallback(0.5, dt_s=0.1, hold_s=0.1)
    pol.reset(11)
    expected = episode_rng(11, "random_policy").random()
    assert pol._rng.random() == expected
