"""Exact statistics for paired closed-loop comparisons (the sweep report's answer).

Every policy of a sweep runs the same seeds, so two policies' episodes of one seed form a
pair that shares its traffic until the egos act differently. For a binary outcome
(collision, TTC breach) per episode:

- :func:`clopper_pearson`: the rate ``k / n`` with its exact (Clopper-Pearson) interval
  (``scipy.stats.binomtest(...).proportion_ci(method="exact")``).
- :func:`mcnemar`: the exact McNemar test: on the ``b + c`` discordant pairs (``b``: the
  event under the reference only, ``c``: under the policy only), ``b ~ Binomial(b + c, 1/2)``
  under "no difference"; two-sided ``scipy.stats.binomtest`` p-value (1 without discordant
  pairs).
- :func:`improvement_score`: the closed-loop improvement score ``IS_cl = (CR_random -
  CR_policy) / (CR_random - CR_oracle)``, the paper's IS (AUCOC ranking against random and
  optimal) carried to closed-loop rates: 0 = chance at the same fallback rate, 1 = the
  oracle. :func:`bootstrap_is` resamples seeds (the pairs, all three policies together) with
  a seeded generator and gives percentile intervals of ``IS_cl`` and of its denominator;
  ``IS_cl`` is *undefined* when the denominator's interval contains 0 (or it is 0): the study
  cannot tell the oracle from chance, so no ratio means anything.
- :func:`mcnemar_power`: the exact power of the two-sided McNemar test at ``alpha`` for ``n``
  pairs, summed over every discordant count (no simulation), for reference rate ``p`` and
  policy rate ``q`` under one of two pairings: ``independent`` (the arms' events independent:
  ``P(b) = p (1 - q)``, ``P(c) = q (1 - p)``) or ``nested`` (the policy's events are a subset
  of the reference's, the most favourable pairing: ``P(b) = p - q``, ``P(c) = 0``).
  :func:`min_detectable_halving` is the smallest reference rate ``p`` (on a 0.001 grid) whose
  halving ``p -> p / 2`` the test detects with the wanted power.
- :func:`holm`: Holm's step-down adjustment of a family of p-values (a study's secondary
  tests).

A test rejects "no difference" at p-value <= ``alpha``. Arrays are ``(n,)`` booleans over the
paired seeds; rates are fractions in [0, 1].
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import binom, binomtest

CONFIDENCE = 0.95
BOOTSTRAP_RESAMPLES = 4000
BOOTSTRAP_SEED = 20240617
"""The report's bootstrap draws come from ``default_rng(BOOTSTRAP_SEED)``: a report is
reproducible from its cells."""
PAIRINGS = ("independent", "nested")


def clopper_pearson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float, float]:
    """``(k / n, low, high)`` with the exact two-sided interval; all NaN when ``n == 0``."""
    if n == 0:
        return math.nan, math.nan, math.nan
    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="exact")
    return k / n, float(ci.low), float(ci.high)


@dataclass(frozen=True)
class McNemar:
    """An exact McNemar test.

    Attributes:
        pairs: paired seeds compared.
        ref_events, policy_events: events under the reference and under the policy.
        b: pairs with the event under the reference only; c: under the policy only.
        p_value: two-sided exact p-value (1.0 without discordant pairs, NaN without pairs).
    """

    pairs: int
    ref_events: int
    policy_events: int
    b: int
    c: int
    p_value: float


def mcnemar(ref: np.ndarray, policy: np.ndarray) -> McNemar:
    """The exact McNemar test of ``policy (n,)`` against ``ref (n,)`` (paired booleans)."""
    r = np.asarray(ref, bool)
    p = np.asarray(policy, bool)
    if r.shape != p.shape or r.ndim != 1:
        raise ValueError(f"paired outcomes need equal 1-D shapes, got {r.shape} and {p.shape}")
    b, c = int(np.sum(r & ~p)), int(np.sum(~r & p))
    if r.size == 0:
        pv = math.nan
    elif b + c == 0:
        pv = 1.0
    else:
        pv = float(binomtest(b, b + c, 0.5).pvalue)
    return McNemar(int(r.size), int(r.sum()), int(p.sum()), b, c, pv)


def improvement_score(cr_random: float, cr_policy: float, cr_oracle: float) -> float:
    """``(CR_random - CR_policy) / (CR_random - CR_oracle)``; NaN when the denominator is 0."""
    den = cr_random - cr_oracle
    return (cr_random - cr_policy) / den if den != 0 else math.nan


@dataclass(frozen=True)
class ImprovementScore:
    """``IS_cl`` with its paired bootstrap interval.

    Attributes:
        value: ``IS_cl`` on the pairs (NaN when undefined).
        low, high: its percentile interval (NaN when undefined).
        denominator: ``CR_random - CR_oracle``; den_low, den_high: its interval.
        defined: the denominator's interval excludes 0 (and it is not 0).
        pairs: seeds with all three policies.
    """

    value: float
    low: float
    high: float
    denominator: float
    den_low: float
    den_high: float
    defined: bool
    pairs: int


def bootstrap_is(
    random: np.ndarray,
    policy: np.ndarray,
    oracle: np.ndarray,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    confidence: float = CONFIDENCE,
) -> ImprovementScore:
    """``IS_cl`` of ``policy`` with ``random`` and ``oracle`` as its ends, paired by seed
    (``(n,)`` booleans each), and percentile intervals from ``resamples`` resamplings of the
    seeds (``default_rng(seed)``). Resamples with a zero denominator are left out of the
    ``IS_cl`` interval."""
    arms = np.stack([np.asarray(a, bool) for a in (random, policy, oracle)]).astype(float)
    n = arms.shape[1]
    nan = math.nan
    if n == 0:
        return ImprovementScore(nan, nan, nan, nan, nan, nan, False, 0)
    cr = arms.mean(axis=1)
    den = float(cr[0] - cr[2])
    idx = np.random.default_rng(seed).integers(n, size=(resamples, n))
    boot = arms[:, idx].mean(axis=2)  # (3, B)
    b_den = boot[0] - boot[2]
    tail = 100 * (1 - confidence) / 2
    d_lo, d_hi = (float(x) for x in np.percentile(b_den, [tail, 100 - tail]))
    defined = den != 0 and not (d_lo <= 0.0 <= d_hi)
    if not defined:
        return ImprovementScore(nan, nan, nan, den, d_lo, d_hi, False, n)
    ok = b_den != 0
    b_is = (boot[0, ok] - boot[1, ok]) / b_den[ok]
    lo, hi = (float(x) for x in np.percentile(b_is, [tail, 100 - tail]))
    value = improvement_score(float(cr[0]), float(cr[1]), float(cr[2]))
    return ImprovementScore(value, lo, hi, den, d_lo, d_hi, True, n)


def _discordant_probs(p: float, q: float, pairing: str) -> tuple[float, float]:
    if pairing == "independent":
        return p * (1.0 - q), q * (1.0 - p)
    if pairing == "nested":
        if q > p:
            raise ValueError(f"a nested pairing needs q <= p, got p = {p}, q = {q}")
        return p - q, 0.0
    raise ValueError(f"unknown pairing {pairing!r}; use {' or '.join(PAIRINGS)}")


def mcnemar_power(
    n: int, p: float, q: float, alpha: float = 0.05, pairing: str = "independent"
) -> float:
    """Exact power of the two-sided exact McNemar test at ``alpha`` with ``n`` pairs, for
    event rates ``p`` (reference) and ``q`` (policy) under ``pairing``."""
    pb, pc = _discordant_probs(p, q, pairing)
    pd = pb + pc
    if n <= 0 or pd <= 0:
        return 0.0
    d = np.arange(n + 1)
    crit = _critical(n, alpha)
    share = pb / pd  # P(a discordant pair is of type b)
    low = np.where(crit >= 0, binom.cdf(crit, d, share), 0.0)  # b <= m
    high = np.where(crit >= 0, binom.sf(d - crit - 1, d, share), 0.0)  # b >= d - m
    reject = np.where(crit >= 0, low + high, 0.0)
    return float(np.sum(binom.pmf(d, n, pd) * reject))


@functools.lru_cache(maxsize=64)
def _critical(n: int, alpha: float) -> np.ndarray:
    """``(n + 1,)`` per discordant count ``d``: the largest ``m`` whose two-sided exact
    p-value ``min(1, 2 P(X <= m))``, ``X ~ Bin(d, 1/2)``, is at most ``alpha`` (-1: none); the
    test rejects when ``min(b, d - b) <= m``. The same p-value as ``binomtest`` at 1/2."""
    crit = np.full(n + 1, -1)
    for dd in range(1, n + 1):
        ms = np.arange(dd // 2 + 1)
        pv = np.minimum(1.0, 2.0 * binom.cdf(ms, dd, 0.5))
        below = np.flatnonzero(pv <= alpha)
        crit[dd] = int(below[-1]) if below.size else -1
    crit.setflags(write=False)
    return crit


def min_detectable_halving(
    n: int, alpha: float = 0.05, power: float = 0.8, pairing: str = "independent"
) -> float:
    """The smallest reference rate ``p`` on the grid 0.001, 0.002, ... 1 whose halving the
    exact McNemar test detects with at least ``power`` at ``n`` pairs; NaN when none does."""
    for p in np.round(np.arange(1, 1001) / 1000.0, 3):
        if mcnemar_power(n, float(p), float(p) / 2.0, alpha, pairing) >= power:
            return float(p)
    return math.nan


def min_detectable_drop(
    n: int, p: float, alpha: float = 0.05, power: float = 0.8, pairing: str = "independent"
) -> float:
    """The smallest drop ``d`` on the grid 0.01, 0.02, ... p (rates, not percent) from the
    reference rate ``p`` to ``p - d`` that the exact McNemar test detects with at least
    ``power`` at ``n`` pairs; NaN when none does (``p`` rounds to below 0.01, or no drop up
    to ``p`` suffices)."""
    for d in np.round(np.arange(1, int(round(p * 100)) + 1) / 100.0, 2):
        q = max(0.0, p - float(d))
        if mcnemar_power(n, p, q, alpha, pairing) >= power:
            return float(d)
    return math.nan


def pairs_for_power(
    p: float, q: float, alpha: float = 0.05, power: float = 0.8, pairing: str = "independent"
) -> int:
    """The smallest ``n`` (doubling, then bisection; power is not monotone in ``n`` on a fine
    scale, so the first ``n`` reached) with ``mcnemar_power(n, p, q) >= power``."""
    hi = 8
    while mcnemar_power(hi, p, q, alpha, pairing) < power:
        hi *= 2
        if hi > 1 << 16:
            raise ValueError(f"no n up to {hi} detects {p} vs {q}")
    lo = hi // 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if mcnemar_power(mid, p, q, alpha, pairing) >= power:
            hi = mid
        else:
            lo = mid
    return hi


def holm(p_values: list[float] | np.ndarray) -> np.ndarray:
    """``(m,)`` Holm-adjusted p-values of ``p_values (m,)``, in their order: the step-down
    ``max over j <= i of min(1, (m - j + 1) p_(j))`` on the ascending ``p_(j)``. Rejecting
    where the adjusted value is ``<= alpha`` controls the family-wise error rate at
    ``alpha`` (the closed test of Bonferroni-tested intersections). NaN inputs raise."""
    p = np.asarray(p_values, dtype=float)
    if p.ndim != 1 or not np.isfinite(p).all():
        raise ValueError(f"holm needs a 1-D array of finite p-values, got {p!r}")
    m = p.size
    order = np.argsort(p, kind="stable")
    steps = np.minimum(1.0, (m - np.arange(m)) * p[order])
    out = np.empty(m)
    out[order] = np.maximum.accumulate(steps)
    return out
