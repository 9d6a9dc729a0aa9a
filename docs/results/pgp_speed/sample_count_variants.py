"""Sample count and clustering frames of the PGP predictor: Table VIII's key figures and the
score jitter per variant (h-pgp4, 12-17 night).

- Table VIII's figures (``predguard evaluate --predictor pgp --max-scenes 120``'s 120 scenes
  of ``/work/data/sumo_id_test``, 5,571 target samples): single-member minADE / minFDE,
  unified minADE, minminADE, meanmaxpADE (m) and the median IS over the table's 8 rows.
  The variants sharing a sample count share the sampled trajectories.
- The score jitter on bench_pgp's N = 50 scene: per score the mean over agents of the
  standard deviation over 8 seeds, over the standard deviation across agents of the seed
  means (0: the score does not move with the seed); ``clustering``: the same samples
  clustered with 8 seeds (bench_pgp's ``score_jitter``), ``all``: the predictor's seed
  (sampling and clustering) varied.

Usage: ``PYTHONPATH=. python docs/results/pgp_speed/sample_count_variants.py [--no-table]``
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

VARIANTS = {
    "64 samples (default)": {},
    "100 samples": {"samples": 100},
    "80 samples": {"samples": 80},
    "100 samples, frames 0 and 3 (PGP's stride 3)": {"samples": 100, "frames": (0, 3)},
    "100 samples, frames 0, 3, 5": {"samples": 100, "frames": (0, 3, 5)},
}


def table8_figures(variants: dict[str, dict]) -> dict[str, dict[str, float]]:
    """Table VIII's key figures per variant (module docstring)."""
    from detectors.table_pgp import table8
    from predictors import registry
    from predictors.base import Prediction
    from predictors.data.dataset import read_manifest
    from predictors.pgp.checkpoint import load_predictor
    from sim.cli.commands.calibrate import load_windows
    from sim.cli.commands.train import network_file

    data = Path("/work/data/sumo_id_test")
    windows = load_windows(data, None)
    pick = np.linspace(0, windows.num_scenes - 1, 120).round().astype(np.int64)
    windows = windows.subset(np.unique(pick))
    base = load_predictor(
        registry.model_dir("pgp", registry.default_weights_root()),
        network_file(read_manifest(data)),
    )
    preds = {name: base.with_options(**opts) for name, opts in variants.items()}
    parts: dict[str, dict[str, list]] = {n: {"per": [], "uc": []} for n in variants}
    futures = []
    for i in range(windows.num_scenes):
        inp = windows.scene(i)
        m = windows.agent_mask[i]
        tgt = windows.target[i, m] & np.isfinite(windows.future[i, m]).all(axis=(1, 2))
        if not tgt.any():
            continue
        drawn: dict[int, tuple] = {}
        for name, p in preds.items():
            if p.samples not in drawn:
                drawn[p.samples] = p.sample(inp)
            samples, ok = drawn[p.samples]
            ids = inp.ids[tgt]
            parts[name]["per"].append(p.cluster(samples[:, tgt], ok[tgt], ids, unified=False))
            parts[name]["uc"].append(p.cluster(samples[:, tgt], ok[tgt], ids, unified=True))
        futures.append(windows.future[i, m][tgt].astype(np.float64))
    future = np.concatenate(futures)

    def joined(ps: list[Prediction]) -> Prediction:
        return Prediction(
            probs=np.concatenate([p.probs for p in ps], 1),
            traj=np.concatenate([p.traj for p in ps], 1),
            valid=np.concatenate([p.valid for p in ps]),
            ids=np.concatenate([p.ids for p in ps]),
            source=ps[0].source,
            mode_names=None,
        )

    out = {}
    for name in variants:
        entries = table8(joined(parts[name]["per"]), joined(parts[name]["uc"]), future)
        by = {(e.row, e.column): e for e in entries}
        out[name] = {
            "minADE single": by[("(mean)minADE", "single")].metric_mean,
            "minFDE single": by[("(mean)minFDE", "single")].metric_mean,
            "minADE unified": by[("minADE (uc)", "ensemble")].metric_mean,
            "minminADE": by[("minminADE", "ensemble")].metric_mean,
            "meanmaxpADE": by[("meanmaxpADE", "ensemble")].metric_mean,
            "IS median": float(np.median([e.improvement for e in entries])),
            "samples": len(future),
        }
    return out


def jitter(variants: dict[str, dict]) -> dict[str, dict[str, float]]:
    """The score jitter per variant (module docstring)."""
    from bench.bench_pgp import _predictor, _scene
    from detectors.detector import FailureDetector

    pgp, _, _ = _predictor()
    inp = _scene(pgp.graph, 50)
    det = FailureDetector()
    names = ("meanAPE", "DE")
    out = {}
    for name, opts in variants.items():
        p = pgp.with_options(**opts)
        samples, ok = p.sample(inp)
        row = {}
        for mode in ("clustering", "all"):
            scores: dict[str, list[np.ndarray]] = {k: [] for k in names}
            for seed in range(8):
                q = p.with_options(seed=seed)
                if mode == "clustering":
                    pred = q.cluster(samples, ok, inp.ids, False)
                else:
                    pred = q.predict(inp)
                sc = det.score(pred, names=names)
                for k in names:
                    scores[k].append(np.asarray(sc[k], np.float64)[ok])
            for k, vals in scores.items():
                a = np.stack(vals)
                row[f"{k} {mode}"] = float(a.std(0).mean() / a.mean(0).std())
        out[name] = row
    return out


def main() -> None:
    torch.set_num_threads(1)
    if "--no-table" not in sys.argv:
        for name, row in table8_figures(VARIANTS).items():
            print(f"{name:46s}", "  ".join(f"{k} {v:.4g}" for k, v in row.items()), flush=True)
    for name, row in jitter(VARIANTS).items():
        print(f"{name:46s}", "  ".join(f"{k} {v:.3f}" for k, v in row.items()), flush=True)


if __name__ == "__main__":
    main()
