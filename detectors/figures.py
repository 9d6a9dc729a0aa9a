"""PNG figures of a report: score histograms for correct vs misclassified samples (the paper's
Fig. 3) and cut-off curves with the optimal and random curves (Fig. 4). Matplotlib, Agg."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from detectors.evaluation import CUTOFF_GRID
from detectors.report import ENS_SCORES, Report, cutoff_curves


def write_figures(report: Report, out_dir: Path) -> dict[str, list[str]]:
    """Write the figures of every data set; returns table key -> figure paths shown after it."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    placed: dict[str, list[str]] = {}
    for r in report.sets:
        fig, axes = plt.subplots(1, len(ENS_SCORES), figsize=(4 * len(ENS_SCORES), 3.2))
        for ax, name in zip(axes, ENS_SCORES, strict=True):
            v = r.scores[name]
            bins = np.linspace(v.min(), v.max() + 1e-9, 31)
            ax.hist(v[r.correct], bins=bins, density=True, alpha=0.6, label="correct")
            if (~r.correct).any():
                ax.hist(v[~r.correct], bins=bins, density=True, alpha=0.6, label="misclassified")
            ax.set_title(name)
            ax.set_xlabel("score")
        axes[0].set_ylabel("density")
        axes[0].legend()
        fig.suptitle(
            f"Ensemble scores, correct vs misclassified ({r.name}, {r.num_samples} samples)"
        )
        fig.tight_layout()
        hist = out_dir / f"fig3_hist_{r.name}.png"
        fig.savefig(hist, dpi=90)
        plt.close(fig)

        curves = cutoff_curves(r)
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
        for ax, (metric, group) in zip(axes, curves.items(), strict=True):
            for name, curve in group.items():
                style = {"optimal": "k--", "random": "k:"}.get(name, "-")
                ax.plot(CUTOFF_GRID, curve, style, label=f"{name} ({curve.mean():.3f})")
            ax.set_xlabel("fraction of samples removed (highest score first)")
            ax.set_ylabel(f"{metric} of remaining samples")
            ax.legend(fontsize=7)
        axes[0].set_title("maneuver stage")
        axes[1].set_title("trajectory stage, m")
        fig.suptitle(f"Cut-off curves ({r.name}); legend: AUCOC")
        fig.tight_layout()
        cut = out_dir / f"fig4_cutoff_{r.name}.png"
        fig.savefig(cut, dpi=90)
        plt.close(fig)
        placed[f"table1_auroc_{r.name}"] = [str(hist)]
        placed[f"table4_traj_{r.name}"] = [str(cut)]
    return placed
