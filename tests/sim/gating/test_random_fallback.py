"""The random fallback: its share of fallback steps, its spells, and the spell-matched twin
``random:RATE:HOLD_S``."""

from __future__ import annotations

import numpy as np
import pytest

from sim.errors import SimError
from sim.gating.policies import GateInput, RandomFallback, make_policy
from tests.fakes.sim import scene


def _spells(policy: RandomFallback, steps: int, seed: int) -> tuple[float, float]:
    """``(share of fallback steps, mean spell in steps)`` over one long episode."""
    policy.reset(seed)
    inp = GateInput(0.0, scene(0.0, 0.0, 5.0))
    on = np.array([policy.decide(inp).fallback for _ in range(steps)])
    starts = np.flatnonzero(on & ~np.r_[False, on[:-1]])
    return float(on.mean()), float(on.sum() / max(len(starts), 1))


def test_a_spell_matched_twin_keeps_the_rate_and_lengthens_the_spells():
    kw = {"thresholds": None, "score_names": ("TE",), "dt_s": 0.1}
    plain = make_policy("random:0.39", **kw)
    twin = make_policy("random:0.39:2.2", **kw)
    assert plain.name == "random:0.39" and twin.name == "random:0.39:2.2"
    assert (plain.hold_steps, twin.hold_steps) == (10, 22)
    share, spell = _spells(plain, 200_000, seed=3)
    share_t, spell_t = _spells(twin, 200_000, seed=3)
    assert share == pytest.approx(0.39, abs=0.01) and share_t == pytest.approx(0.39, abs=0.01)
    # back-to-back activations merge into one spell, so spells run a little over the hold
    assert 10 <= spell < 10 * 1.7 and 22 <= spell_t < 22 * 1.7
    assert spell_t > 1.8 * spell


@pytest.mark.parametrize(
    "bad", ["random:0.3:x", "random:0.3:0", "random:0.3:nan", "random:0.3:1e9"]
)
def test_a_bad_hold_is_refused(bad):
    with pytest.raises(SimError, match="random policy hold must be seconds"):
        make_policy(bad, thresholds=None, score_names=("TE",), dt_s=0.1)
