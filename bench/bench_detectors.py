"""Detector speed: every score for N = 50 agents, K = 5 members per step (target < 1 ms on one
thread), and offline evaluation throughput in samples/s.

Baseline (same run): the same scores computed one by one without sharing intermediates
(``ScoreSpec.compute`` outside :func:`detectors.scores.sharing`).
"""

from __future__ import annotations

import contextlib
import time

import numpy as np

from detectors.detector import FailureDetector
from detectors.report import evaluate_sets
from detectors.samples import EvalSet
from detectors.scores import REGISTRY
from predictors.base import TF, Prediction, Z


def _prediction(rng: np.random.Generator, k: int, n: int, edl: bool = False) -> Prediction:
    if edl:
        alpha = 1.0 + rng.gamma(1.0, 3.0, size=(k, n, Z))
        probs = alpha / alpha.sum(-1, keepdims=True)
    else:
        alpha, probs = None, rng.dirichlet(np.ones(Z), size=(k, n))
    traj = rng.normal(size=(k, n, Z, TF, 2)) * 2.0 + 50.0
    return Prediction(probs, traj, np.ones(n, bool), np.arange(n), alpha=alpha)


def _times_ms(fn, repeats: int) -> np.ndarray:
    fn()  # warm-up
    out = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        fn()
        out[i] = (time.perf_counter() - t0) * 1e3
    return out


def _one_thread():
    try:
        from threadpoolctl import threadpool_limits

        return threadpool_limits(1)
    except ImportError:  # numpy's elementwise ops are single-threaded anyway
        return contextlib.nullcontext()


def run(quick: bool = False) -> dict:
    """Median / p95 per-step scoring time and evaluation throughput (JSON-able)."""
    rng = np.random.default_rng(0)
    repeats = 200 if quick else 2000
    ens = _prediction(rng, 5, 50)
    edl = _prediction(rng, 1, 50, edl=True)
    det = FailureDetector()
    with _one_thread():
        step = _times_ms(lambda: det.score(ens), repeats)
        edl_step = _times_ms(lambda: det.score(edl), repeats)

        def unshared() -> None:
            for spec in REGISTRY.values():
                if spec.applicable(ens):
                    spec.compute(ens)

        base = _times_ms(unshared, max(repeats // 4, 50))

        m = 2000 if quick else 10000
        sets = []
        for i, name in enumerate(("id", "shift")):
            p = _prediction(rng, 5, m)
            e = _prediction(rng, 1, m, edl=True)
            label = np.argmax(p.probs.mean(0) + rng.normal(0, 0.2 * (i + 1), (m, Z)), -1)
            future = p.traj[0, np.arange(m), label] + rng.normal(0, 1.0, (m, TF, 2))
            sets.append(EvalSet(name, p, label, future, e))
        t0 = time.perf_counter()
        evaluate_sets(sets)
        eval_s = time.perf_counter() - t0
    n_scores = len(det.score(ens).values)
    return {
        "score_step_N50_K5": {
            "scores": n_scores,
            "median_ms": float(np.median(step)),
            "p95_ms": float(np.percentile(step, 95)),
            "target_ms": 1.0,
            "meets_target": bool(np.median(step) < 1.0),
            "speedup_vs_unshared": float(np.median(base) / np.median(step)),
            "unshared_median_ms": float(np.median(base)),
        },
        "score_step_edl_N50": {
            "median_ms": float(np.median(edl_step)),
            "p95_ms": float(np.percentile(edl_step, 95)),
        },
        "evaluate": {
            "samples": 2 * m,
            "seconds": eval_s,
            "samples_per_s": 2 * m / eval_s,
            "note": "evaluate_sets (all tables, no figures) on 2 synthetic data sets, K=5 + EDL",
        },
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=2))
