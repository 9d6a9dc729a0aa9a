"""``predguard calibrate``: alarm thresholds for every score from in-distribution data.

Weights: a weights root (:mod:`predictors.registry`: the deep ensemble of family ``grip``
and/or the evidential model of ``grip_edl``), or ``DIR`` itself holds one predictor. Writes
``DIR/calibration.json`` (see :mod:`detectors.calibration`), keeping the gate section of an
existing file for the same weights (``predguard calibrate-gate``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from detectors.base import DetectorError
from sim.cli.options import finite

EDL_SCORE_NAMES = ("TE_edl", "DE_edl", "MI_edl", "NMaP_edl", "u")


def load_weights(weights: Path) -> tuple[object | None, object | None]:
    """``(ensemble, edl)`` predictors under ``weights`` (either may be None, not both): a
    weights root with the ``grip`` and/or ``grip_edl`` families, or one model folder
    (:func:`predictors.registry.find_models`)."""
    root = Path(weights)
    if not root.is_dir():
        raise DetectorError(f"weights directory {root} does not exist")
    from predictors.checkpoint import load_predictor
    from predictors.registry import find_models

    found = find_models(root)
    ens = load_predictor(found["ensemble"]) if "ensemble" in found else None
    edl = load_predictor(found["edl"]) if "edl" in found else None
    return ens, edl


def predict_fn(predictor: object):
    """``PredictionInput -> Prediction`` of a loaded predictor."""
    return predictor.predict  # type: ignore[attr-defined]


def predict_dataset(name: str, windows, ens: object, edl: object | None, progress: bool):
    """An :class:`~detectors.samples.EvalSet` of the target samples of ``windows``.

    Uses the predictors' batched ``predict_windows`` when it is available, else one
    ``Predictor.predict`` call per scene (with a progress bar).
    """
    from detectors.samples import collect_samples, samples_from_predictions

    try:
        from predictors.inference import predict_windows
    except ImportError:
        predict_windows = None
    if predict_windows is None:
        other = None if edl is None else predict_fn(edl)
        return collect_samples(name, windows, predict_fn(ens), other, progress=progress)
    if windows.num_samples == 0:
        raise DetectorError(f"data set {name} has no target samples")
    try:
        windows.validate()
    except ValueError as exc:
        raise DetectorError(f"data set {name}: {exc}") from None
    ens_pred, index = predict_windows(ens, windows)
    edl_pred = None
    if edl is not None:
        edl_pred, _ = predict_windows(edl, windows)  # same windows: same sample order
    return samples_from_predictions(name, windows, ens_pred, index, edl_pred)


def load_windows(data: Path, max_scenes: int | None):
    """The scene windows of one data directory, optionally only the first ``max_scenes``."""
    import numpy as np

    from predictors.data.dataset import load_dataset

    windows, _manifest = load_dataset(data)
    if max_scenes is not None and windows.num_scenes > max_scenes:
        windows = windows.subset(np.arange(max_scenes))
    return windows


def dataset_names(paths: list[Path]) -> list[str]:
    """Short unique names for data directories (their base names)."""
    names: list[str] = []
    for p in paths:
        base = Path(p).resolve().name or "data"
        name, i = base, 2
        while name in names:
            name, i = f"{base}_{i}", i + 1
        names.append(name)
    return names


def _kept_gate(weights: Path, current_hash: str):
    """The ``gate`` section of an existing calibration of the same weights (it depends on
    the weights, not on the per-agent thresholds), else None."""
    from detectors.calibration import load_calibration

    try:
        old = load_calibration(weights, check_hash=False)
    except DetectorError:
        return None
    return old.gate if old.weights_hash == current_hash else None


def register(app: typer.Typer) -> None:
    """Add the ``calibrate`` command to the CLI."""

    @app.command("calibrate")
    def calibrate_command(
        data: Annotated[
            list[Path], typer.Argument(help="In-distribution validation data directories.")
        ],
        weights: Annotated[Path, typer.Option("--weights", help="Weights directory.")],
        rate: Annotated[
            float,
            typer.Option("--rate", callback=finite, help="Target false-alarm rate on ID samples."),
        ] = 0.05,
        max_scenes: Annotated[
            int | None,
            typer.Option("--max-scenes", min=1, max=10**9, help="Use only the first N scenes."),
        ] = None,
        quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    ) -> None:
        """Calibrate thresholds of every score at --rate false alarms on in-distribution DATA."""
        import numpy as np

        from detectors.calibration import calibrate, weights_hash
        from detectors.detector import FailureDetector

        if not 0.0 < rate < 1.0:
            raise DetectorError(f"--rate must be in (0, 1), got {rate}")
        ens, edl = load_weights(weights)
        ens_parts: list[dict] = []
        edl_parts: list[dict] = []
        for path, name in zip(data, dataset_names(data), strict=True):
            windows = load_windows(path, max_scenes)
            main, other = (ens, edl) if ens is not None else (edl, None)
            samples = predict_dataset(name, windows, main, other, progress=not quiet)
            if ens is not None:
                ens_parts.append(dict(FailureDetector().score(samples.ensemble).values))
            edl_pred = samples.edl if ens is not None else samples.ensemble
            if edl is not None and edl_pred is not None:
                edl_parts.append(dict(FailureDetector(EDL_SCORE_NAMES).score(edl_pred).values))
        values: dict[str, np.ndarray] = {}
        for parts in (ens_parts, edl_parts):
            if parts:
                for key in parts[0]:
                    values[key] = np.concatenate([p[key] for p in parts])
        if ens is None:  # an EDL model alone: only its own scores
            values = {k: v for k, v in values.items() if k in EDL_SCORE_NAMES}
        cal = calibrate(
            values, rate=rate, weights_hash=weights_hash(weights), data=[str(p) for p in data]
        )
        cal = cal.with_gate(_kept_gate(weights, cal.weights_hash))
        path = cal.save(weights)
        typer.echo(
            f"wrote {path}: {len(cal.thresholds)} scores, {cal.num_samples} samples, "
            f"target false-alarm rate {rate:g}"
        )
        for name, t in cal.thresholds.items():
            typer.echo(
                f"  {name:10s} threshold {t:10.4f}  (ID alarm rate {cal.achieved[name]:.3f})"
            )
