"""The report's exact statistics on hand-computable cases and against brute force."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.stats import binomtest

from sim.experiments.paired_stats import (
    bootstrap_is,
    clopper_pearson,
    holm,
    improvement_score,
    mcnemar,
    mcnemar_power,
    min_detectable_drop,
    min_detectable_halving,
    pairs_for_power,
)


def test_clopper_pearson_closed_forms():
    # k = 0: upper = 1 - (alpha/2)^(1/n); k = n: lower = (alpha/2)^(1/n)
    assert clopper_pearson(0, 10) == pytest.approx((0.0, 0.0, 1 - 0.025**0.1))
    assert clopper_pearson(10, 10) == pytest.approx((1.0, 0.025**0.1, 1.0))
    # 5/10: the tabulated exact interval [0.1871, 0.8129]
    assert clopper_pearson(5, 10) == pytest.approx((0.5, 0.18709, 0.81291), abs=1e-5)
    assert all(math.isnan(v) for v in clopper_pearson(0, 0))


def pairs(b: int, c: int, both: int, neither: int) -> tuple[np.ndarray, np.ndarray]:
    ref = [True] * b + [False] * c + [True] * both + [False] * neither
    pol = [False] * b + [True] * c + [True] * both + [False] * neither
    return np.array(ref), np.array(pol)


def test_mcnemar_hand_cases():
    # the level-1 figure: 10 seeds collided under ungated only, 1 under the gate only
    t = mcnemar(*pairs(10, 1, 1, 28))
    assert (t.pairs, t.ref_events, t.policy_events, t.b, t.c) == (40, 11, 2, 10, 1)
    assert t.p_value == pytest.approx(2 * (1 + 11) / 2**11)  # 0.01172
    assert mcnemar(*pairs(6, 0, 0, 4)).p_value == pytest.approx(2 * 0.5**6)
    assert mcnemar(*pairs(0, 0, 3, 7)).p_value == 1.0  # no discordant pair
    assert math.isnan(mcnemar(np.zeros(0, bool), np.zeros(0, bool)).p_value)
    with pytest.raises(ValueError):
        mcnemar(np.zeros(3, bool), np.zeros(4, bool))


def test_improvement_score_and_its_bootstrap():
    assert improvement_score(0.3, 0.2, 0.1) == pytest.approx(0.5)
    assert improvement_score(0.3, 0.3, 0.1) == 0.0 and improvement_score(0.3, 0.1, 0.1) == 1.0
    assert math.isnan(improvement_score(0.2, 0.1, 0.2))
    n = 200
    rng = np.random.default_rng(0)
    random = rng.random(n) < 0.4
    oracle = random & (rng.random(n) < 0.2)  # the oracle avoids most of random's events
    policy = random & (rng.random(n) < 0.7)
    s = bootstrap_is(random, policy, oracle)
    cr = [a.mean() for a in (random, policy, oracle)]
    assert s.defined and s.pairs == n
    assert s.value == pytest.approx(improvement_score(*cr))
    assert s.low < s.value < s.high and s.den_low > 0
    assert bootstrap_is(random, policy, oracle) == s  # seeded: reproducible
    # random and oracle indistinguishable: undefined
    same = bootstrap_is(random, policy, random.copy())
    assert not same.defined and math.isnan(same.value) and same.denominator == 0.0
    u = bootstrap_is(*(np.array([True, False, False, False]),) * 3)
    assert not u.defined


def test_bootstrap_interval_matches_the_exact_bootstrap_distribution():
    """n = 6: every one of the 6^6 resamples enumerated; the seeded Monte-Carlo percentile
    intervals agree with the exact bootstrap distribution's quantiles."""
    random = np.array([1, 1, 1, 1, 0, 0], bool)
    oracle = np.array([0, 0, 1, 0, 0, 0], bool)
    policy = np.array([1, 0, 1, 0, 0, 0], bool)
    den, score = [], []
    for idx in itertools.product(range(6), repeat=6):
        i = list(idx)
        d = random[i].mean() - oracle[i].mean()
        den.append(d)
        if d != 0:
            score.append((random[i].mean() - policy[i].mean()) / d)
    s = bootstrap_is(random, policy, oracle, resamples=40000)
    # the distributions are discrete (steps of 1/6 and coarser): the quantiles fall on atoms
    assert (s.den_low, s.den_high) == pytest.approx(tuple(np.percentile(den, [2.5, 97.5])))
    assert (s.low, s.high) == pytest.approx(tuple(np.percentile(score, [2.5, 97.5])))
    assert s.denominator == pytest.approx(0.5) and s.value == pytest.approx(2 / 3)


def brute_power(n: int, pb: float, pc: float, sims: int, rng) -> float:
    """Monte Carlo: draw n pairs, count discordant b/c, test with scipy's binomtest."""
    hits = 0
    for _ in range(sims):
        u = rng.random(n)
        b = int(np.sum(u < pb))
        c = int(np.sum((u >= pb) & (u < pb + pc)))
        if b + c and binomtest(b, b + c, 0.5).pvalue <= 0.05:
            hits += 1
    return hits / sims


def test_power_hand_cases_and_monte_carlo():
    # nested, p - q = 1: all n pairs discordant of type b; 6 needed (2 * 0.5^6 < 0.05)
    assert mcnemar_power(6, 1.0, 0.0, pairing="nested") == pytest.approx(1.0)
    assert mcnemar_power(5, 1.0, 0.0, pairing="nested") == 0.0
    # nested, p - q = 0.5 at n = 6: only b = 6 rejects, P = 0.5^6
    assert mcnemar_power(6, 0.5, 0.0, pairing="nested") == pytest.approx(0.5**6)
    assert mcnemar_power(10, 0.2, 0.2) > 0.0  # two-sided: differences either way count
    rng = np.random.default_rng(5)
    for n, p, q in [(40, 0.3, 0.1), (60, 0.2, 0.1), (25, 0.5, 0.25)]:
        exact = mcnemar_power(n, p, q)
        mc = brute_power(n, p * (1 - q), q * (1 - p), 4000, rng)
        assert exact == pytest.approx(mc, abs=0.025)  # ~4 MC standard errors
    with pytest.raises(ValueError):
        mcnemar_power(10, 0.1, 0.2, pairing="nested")


def test_min_detectable_halving_is_the_first_rate_with_the_power():
    for pairing in ("independent", "nested"):
        p = min_detectable_halving(40, pairing=pairing)
        assert mcnemar_power(40, p, p / 2, pairing=pairing) >= 0.8
        below = round(p - 0.001, 3)
        assert mcnemar_power(40, below, below / 2, pairing=pairing) < 0.8
    # more pairs detect smaller rates; the nested pairing is the easier one
    assert min_detectable_halving(300) < min_detectable_halving(40)
    assert min_detectable_halving(300, pairing="nested") < min_detectable_halving(300)
    n = pairs_for_power(0.05, 0.01)
    assert mcnemar_power(n, 0.05, 0.01) >= 0.8 > mcnemar_power(n - 1, 0.05, 0.01)


def test_min_detectable_drop_is_the_first_drop_with_the_power():
    d = min_detectable_drop(300, 0.7)
    assert mcnemar_power(300, 0.7, 0.7 - d) >= 0.8
    assert mcnemar_power(300, 0.7, round(0.7 - d + 0.01, 2)) < 0.8
    assert min_detectable_drop(40, 0.7) > d  # fewer pairs need a larger drop
    assert math.isnan(min_detectable_drop(5, 0.1))  # no drop up to 0.1 reaches the power


def _closed_test_rejects(p: np.ndarray, alpha: float) -> np.ndarray:
    """Brute force: H_i is rejected when every intersection containing i is rejected by
    Bonferroni (``min p_j <= alpha / |S|`` over S)."""
    m = p.size
    out = np.ones(m, bool)
    for mask in range(1, 1 << m):
        members = [j for j in range(m) if mask >> j & 1]
        if min(p[members]) > alpha / len(members):
            out[members] = False
    return out


def test_holm_matches_the_closed_bonferroni_test() -> None:
    rng = np.random.default_rng(5)
    for _ in range(200):
        p = rng.uniform(0, 0.2, size=int(rng.integers(1, 7)))
        adjusted = holm(p)
        assert np.all(adjusted >= p) and np.all(adjusted <= 1.0)
        for alpha in (0.01, 0.05, 0.1):
            assert np.array_equal(adjusted <= alpha, _closed_test_rejects(p, alpha))


def test_holm_known_case_and_bad_input() -> None:
    # sorted 0.01, 0.02, 0.04 -> 3 * 0.01, max(0.03, 2 * 0.02), max(0.04, 0.04)
    assert np.allclose(holm([0.04, 0.01, 0.02]), [0.04, 0.03, 0.04])
    with pytest.raises(ValueError):
        holm([0.01, float("nan")])
