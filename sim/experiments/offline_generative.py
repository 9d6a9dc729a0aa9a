"""Offline Table VII of a sampling predictor family (``predguard evaluate --predictor
trajectron``): predictions on a data set's target samples, the table of
:mod:`detectors.table_generative`, and the minADE bar against the kinematic baseline with
GRIP+++ beside it, written as ``table7_<family>.md`` / ``.csv`` / ``.json``."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from detectors.base import DetectorError
from detectors.table_generative import table7, to_csv, to_markdown
from predictors import registry
from predictors.base import Prediction, Predictor, PredictorError
from predictors.data.dataset import SceneWindows
from predictors.inference import predict_windows

BAR_IMPROVEMENT = 0.30
"""The issue's bar: minADE at least 30% below the kinematic baseline's."""


def _predict(predictor: Predictor, windows: SceneWindows, batch_scenes: int) -> Prediction:
    import torch

    # One thread, as in the loop: with two, OpenMP's barriers on an oversubscribed machine
    # wait for the other thread's time slice at every op (measured >10x slower here).
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        pred, _ = predict_windows(predictor, windows, batch_scenes=batch_scenes)
    finally:
        torch.set_num_threads(threads)
    names = getattr(predictor, "mode_names", None)
    if pred.num_modes != 4 or names is not None:
        pred = replace(pred, mode_names=None)  # latent modes have no maneuver names
    return pred


def _min_ade(pred: Prediction, future: np.ndarray, keep: np.ndarray, member_mean: bool) -> float:
    """Mean over ``keep`` samples of the min over modes of the ADE (of the member-mean
    trajectories when ``member_mean``, as ``predguard predict-eval``; else over all K Z)."""
    traj = pred.traj[:, keep].astype(np.float64)
    if member_mean:
        traj = traj.mean(0, keepdims=True)
    ade = np.linalg.norm(traj - future[keep][None, :, None], axis=-1).mean(-1)  # (K, M, Z)
    return float(ade.min(axis=(0, 2)).mean())


def evaluate_family(
    family: str,
    windows: SceneWindows,
    weights: Path | str | None,
    out: Path | str,
    title: str,
    batch_scenes: int = 8,
) -> dict:
    """Table VII of ``family`` on ``windows`` plus the minADE bar; writes the files to
    ``out`` and returns the figures (also in ``table7_<family>.json``).

    ``weights`` is a weights root or the family's model folder (``None``: shipped). The
    GRIP+++ row is left out when the root holds no GRIP ensemble.
    """
    predictor = registry.load(family, weights)
    pred = _predict(predictor, windows, batch_scenes)
    targets = windows.target & windows.agent_mask
    index = np.argwhere(targets)
    future = windows.future[index[:, 0], index[:, 1]].astype(np.float64)
    keep = pred.valid & np.isfinite(future).all(axis=(1, 2))
    if not keep.any():
        raise DetectorError(f"{family}: no valid prediction with a finite future")
    table = table7(pred.select(np.flatnonzero(keep)), future[keep])
    baselines = {
        "kinematic_minADE_m (4 maneuvers)": _min_ade(
            _predict(registry.load("kinematic"), windows, 64), future, keep, member_mean=True
        )
    }
    try:
        grip = _predict(registry.load("grip", weights), windows, 64)
    except PredictorError:  # a weights root without GRIP: that row is optional
        grip = None
    if grip is not None:
        baselines["grip_minADE_m (4 maneuvers, member mean)"] = _min_ade(grip, future, keep, True)
        baselines["grip_minminADE_m (K x 4)"] = _min_ade(grip, future, keep, False)
    kin = baselines["kinematic_minADE_m (4 maneuvers)"]
    single = table.quality["single_minADE_m"]
    ens = table.quality["ensemble_minminADE_m"]
    bar = {
        "kinematic_minADE_m": kin,
        "single_minADE_m": single,
        "improvement": 1.0 - single / kin,
        "met": bool(single <= (1.0 - BAR_IMPROVEMENT) * kin),
        "ensemble_minminADE_m": ens,
        "ensemble_improvement": 1.0 - ens / kin,
        "ensemble_met": bool(ens <= (1.0 - BAR_IMPROVEMENT) * kin),
    }
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    md = to_markdown(table, title, baselines)
    md += (
        f"\nBar (issue 18: minADE at least 30% below the kinematic baseline's {kin:.3f} m over "
        f"its 4 maneuvers): the single model's minADE over its {table.modes} modes, "
        f"{single:.3f} m, is {100 * bar['improvement']:.1f}% below it: "
        f"**{'met' if bar['met'] else 'not met'}**; the ensemble's min over its "
        f"{table.members * table.modes} modes, {ens:.3f} m, is "
        f"{100 * bar['ensemble_improvement']:.1f}% below it: "
        f"**{'met' if bar['ensemble_met'] else 'not met'}**.\n"
    )
    (out / f"table7_{family}.md").write_text(md)
    (out / f"table7_{family}.csv").write_text(to_csv(table))
    figures = {
        "samples": table.samples,
        "invalid": int((~keep).sum()),
        "rows": {
            label: {
                "single": None
                if s is None
                else [s.optimal, s.uncertainty, s.random, s.improvement],
                "ensemble": [e.optimal, e.uncertainty, e.random, e.improvement],
            }
            for label, (s, e) in table.rows.items()
        },
        "quality": table.quality,
        "baselines": baselines,
        "bar": bar,
        "inference": getattr(predictor, "inference", ""),
    }
    (out / f"table7_{family}.json").write_text(json.dumps(figures, indent=2))
    return figures


def calibrate_family(
    family: str,
    windows: SceneWindows,
    weights: Path | str | None,
    data_name: str = "",
    rate: float = 0.05,
    network: Path | None = None,
) -> Path:
    """Per-agent alarm thresholds of every trajectory score that applies to ``family``'s
    predictions on ``windows`` (in-distribution), at false-alarm ``rate``, written to the
    family's model folder as ``calibration.json`` (with its weights hash); ``predguard
    run --predictor FAMILY`` reads them from there. ``network``: the SUMO net file of the
    windows, for a family that predicts on a lane graph (``for_network``, PGP).

    Raises:
        PredictorError: a lane-graph family without ``network``.
    """
    from detectors.calibration import calibrate, weights_hash
    from detectors.registry import REGISTRY, Stage

    model = registry.model_dir(family, weights)
    assert model is not None
    predictor = registry.load(family, model)
    bind = getattr(predictor, "for_network", None)
    if bind is not None:
        if network is None:
            raise PredictorError(f"{family} predicts on a lane graph: its data must be SUMO's")
        predictor = bind(network)
    pred = _predict(predictor, windows, batch_scenes=8)
    ok = pred.usable_agents()
    scores = {
        name: spec.compute(pred, None, ok)[ok]
        for name, spec in REGISTRY.items()
        if spec.stage == Stage.TRAJECTORY
        and spec.applicable(pred)
        and name not in ("APE_z", "FPE_z")
    }
    cal = calibrate(scores, rate, weights_hash(model), (data_name,) if data_name else ())
    return cal.save(model)


def main(argv: list[str] | None = None) -> int:
    """``python -m sim.experiments.offline_generative calibrate FAMILY DATA [WEIGHTS]``."""
    import sys

    from predictors.data.dataset import load_dataset, read_manifest
    from sim.cli.commands.train import network_file

    args = sys.argv[1:] if argv is None else argv
    if len(args) not in (3, 4) or args[0] != "calibrate":
        print("usage: python -m sim.experiments.offline_generative calibrate FAMILY DATA [WEIGHTS]")
        return 2
    windows, _ = load_dataset(args[2])
    try:  # the data set's own network, for the families that predict on its lane graph
        network = network_file(read_manifest(args[2]))
    except PredictorError:
        network = None  # not SUMO data
    weights = args[3] if len(args) == 4 else None
    path = calibrate_family(args[1], windows, weights, args[2], network=network)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
