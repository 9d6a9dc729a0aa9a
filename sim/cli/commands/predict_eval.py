"""``predguard predict-eval``: prediction quality of the ensemble, its members, the EDL model
and the kinematic baseline on a data set (maneuver accuracy, confusion, ADE/FDE)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer


def evaluate_models(weights: Path, data: Path, batch_scenes: int = 256) -> dict:
    """Metrics per model name (``ensemble``, ``ensemble[k]``, ``edl``, ``kinematic``)."""
    import numpy as np

    from predictors.baselines.kinematic import KinematicPredictor
    from predictors.checkpoint import load_predictor
    from predictors.data.dataset import load_dataset
    from predictors.evaluation import maneuver_metrics
    from predictors.inference import predict_windows
    from predictors.registry import find_models

    models = find_models(weights)
    windows, _ = load_dataset(data)
    ok_label = (windows.label >= 0) & (windows.label < 4)
    results: dict[str, dict] = {}
    predictors = {name: load_predictor(path) for name, path in models.items()}
    predictors["kinematic"] = KinematicPredictor()
    for name, predictor in predictors.items():
        pred, index = predict_windows(predictor, windows, batch_scenes=batch_scenes)
        label = windows.label[index[:, 0], index[:, 1]].astype(np.int64)
        future = windows.future[index[:, 0], index[:, 1]]
        keep = pred.valid & ok_label[index[:, 0], index[:, 1]]
        label, future = label[keep], future[keep]
        probs, traj = pred.probs[:, keep], pred.traj[:, keep]
        results[name] = maneuver_metrics(probs.mean(0), traj.mean(0), future, label)
        results[name]["invalid"] = int((~pred.valid).sum())
        if pred.num_members > 1:
            for k in range(pred.num_members):
                results[f"{name}[{k}]"] = maneuver_metrics(probs[k], traj[k], future, label)
    return results


def format_table(results: dict) -> list[str]:
    """A fixed-width table, one model per row, and the confusion matrices."""
    cols = ("samples", "acc", "ADE", "FDE", "minADE", "minFDE")
    widths = (8, 6, 6, 6, 7, 7)
    head = f"{'model':14s} " + " ".join(f"{c:>{w}s}" for c, w in zip(cols, widths, strict=True))
    lines = [head]
    for name, m in results.items():
        if not m.get("samples"):
            lines.append(f"{name:14s} {0:8d}")
            continue
        lines.append(
            f"{name:14s} {m['samples']:8d} {m['accuracy']:6.3f} {m['ade_true_m']:6.2f} "
            f"{m['fde_true_m']:6.2f} {m['min_ade_m']:7.2f} {m['min_fde_m']:7.2f}"
        )
    lines.append("ADE/FDE under the true maneuver; min over the 4 maneuvers; metres")
    for name, m in results.items():
        if "[" in name or not m.get("samples"):
            continue
        labels = m["confusion_labels"]
        lines.append(f"confusion {name} (rows true, columns predicted: {' '.join(labels)})")
        for lab, row in zip(labels, m["confusion"], strict=True):
            lines.append(f"  {lab:9s}" + "".join(f"{v:8d}" for v in row))
    return lines


def register(app: typer.Typer) -> None:
    """Add the ``predict-eval`` command to the CLI."""

    @app.command("predict-eval")
    def predict_eval_command(
        data: Annotated[
            Path, typer.Argument(help="Data directory written by `predguard collect`.")
        ],
        weights: Annotated[
            Path,
            typer.Option("--weights", help="Checkpoint dir, or a root with ensemble/ and edl/."),
        ],
        as_json: Annotated[
            bool, typer.Option("--json", help="Print JSON instead of a table.")
        ] = False,
        batch_scenes: Annotated[
            int, typer.Option("--batch-scenes", min=1, max=100_000, help="Scenes per pass.")
        ] = 256,
    ) -> None:
        """Maneuver accuracy, confusion, ADE/FDE (true maneuver) and minADE/minFDE on DATA."""
        results = evaluate_models(weights, data, batch_scenes)
        if as_json:
            typer.echo(json.dumps(results, indent=2))
        else:
            for line in format_table(results):
                typer.echo(line)
