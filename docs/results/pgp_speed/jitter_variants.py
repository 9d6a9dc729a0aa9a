"""Seed-to-seed spread of the PGP scores for several K-means settings (h-pgp3, 12-17 evening).

bench_pgp's N = 50 scene, sampled once; the same samples clustered with 8 seeds per setting.
Per score: the mean over agents of the standard deviation over seeds, over the standard
deviation across agents of the seed means (0: the score does not move with the seed).
Usage: ``PYTHONPATH=. python docs/results/pgp_speed/jitter_variants.py``
"""

from __future__ import annotations

import numpy as np
import torch

from bench.bench_pgp import _predictor, _scene
from detectors.detector import FailureDetector

VARIANTS = {
    "1 start, 3 updates": dict(n_init=1, prune_after=None, max_iter=3),
    "1 start, 2 updates": dict(n_init=1, prune_after=None, max_iter=2),
    "2 starts pruned after 1, 2 updates": dict(n_init=2, prune_after=1, max_iter=2),
    "3 starts pruned after 1, 3 updates": dict(n_init=3, prune_after=1, max_iter=3),
    "3 starts pruned after 1, 2 updates": dict(n_init=3, prune_after=1, max_iter=2),
    "3 starts to the end, 3 updates": dict(n_init=3, prune_after=None, max_iter=3),
}


def main() -> None:
    torch.set_num_threads(1)
    pgp, _, _ = _predictor()
    inp = _scene(pgp.graph, 50)
    samples, ok = pgp.sample(inp)
    det = FailureDetector()
    for name, opts in VARIANTS.items():
        scores: dict[str, list[np.ndarray]] = {"meanAPE": [], "DE": []}
        for seed in range(8):
            pred = pgp.with_options(seed=seed, **opts).cluster(samples, ok, inp.ids, False)
            sc = det.score(pred, names=tuple(scores))
            for key in scores:
                scores[key].append(np.asarray(sc[key], np.float64)[ok])
        row = []
        for key, vals in scores.items():
            a = np.stack(vals)
            row.append(f"{key} {a.std(0).mean() / a.mean(0).std():.3f}")
        print(f"{name:38s}", "  ".join(row))


if __name__ == "__main__":
    main()
