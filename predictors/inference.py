"""Fast offline inference over many scene windows at once.

``predict_windows`` batches ``batch_scenes`` padded scenes per forward pass (predictors with a
``predict_scenes`` method: the GRIP+++ models and the kinematic baseline; any other
``Predictor`` falls back to one ``predict`` call per scene) and returns the predictions of the
``target`` samples only, flattened into the agent axis.
"""

from __future__ import annotations

import numpy as np

from predictors.base import Prediction, Predictor
from predictors.data.dataset import SceneWindows


def predict_windows(
    predictor: Predictor, windows: SceneWindows, batch_scenes: int = 256
) -> tuple[Prediction, np.ndarray]:
    """Predict every target sample of ``windows``.

    Args:
        predictor: any predictor; batched if it has ``predict_scenes``.
        windows: ``S`` scene windows.
        batch_scenes: scenes per forward pass.

    Returns:
        A :class:`Prediction` with ``N = M`` target samples (``probs (K, M, Z)``,
        ``traj (K, M, Z, TF, 2)``, ``valid (M,)``, ``ids (M,)``, ``alpha`` if evidential,
        ``samples (K, M, S, TF, 2)`` if the predictor samples trajectories) and
        ``index (M, 2)`` int64 (scene, agent slot) of each sample in ``windows``.
    """
    targets = windows.target & windows.agent_mask
    index = np.argwhere(targets).astype(np.int64)
    parts: dict[str, list[np.ndarray]] = {}
    batched = hasattr(predictor, "predict_scenes")
    for start in range(0, windows.num_scenes, batch_scenes):
        sl = np.arange(start, min(start + batch_scenes, windows.num_scenes))
        tgt = targets[sl]
        if not tgt.any():
            continue
        if batched:
            n = int(np.flatnonzero(windows.agent_mask[sl].any(0)).max()) + 1
            out = predictor.predict_scenes(
                windows.hist[sl, :n],
                windows.valid[sl, :n],
                windows.kind[sl, :n],
                windows.agent_mask[sl, :n],
            )
            m = tgt[:, :n]
            _append(parts, "probs", out["probs"][:, m])
            _append(parts, "traj", out["traj"][:, m])
            _append(parts, "valid", out["valid"][m])
            if "alpha" in out:
                _append(parts, "alpha", out["alpha"][:, m])
        else:
            for i in sl:
                real = np.flatnonzero(windows.agent_mask[i])
                pred = predictor.predict(windows.scene(int(i)))
                pick = np.flatnonzero(targets[i, real])
                _append(parts, "probs", pred.probs[:, pick])
                _append(parts, "traj", pred.traj[:, pick])
                _append(parts, "valid", pred.valid[pick])
                if pred.alpha is not None:
                    _append(parts, "alpha", pred.alpha[:, pick])
                if pred.samples is not None:
                    _append(parts, "samples", pred.samples[:, pick])
    if not parts:
        raise ValueError("no target samples in the windows")
    if len(parts.get("samples", ())) != len(parts["probs"]):
        parts.pop("samples", None)  # only some scenes came with samples: none are kept
    axis = {"probs": 1, "traj": 1, "alpha": 1, "samples": 1, "valid": 0}
    cat = {k: np.concatenate(v, axis=axis[k]) for k, v in parts.items()}
    pred = Prediction(
        probs=cat["probs"],
        traj=cat["traj"],
        valid=cat["valid"],
        ids=windows.ids[index[:, 0], index[:, 1]],
        alpha=cat.get("alpha"),
        source=getattr(predictor, "name", ""),
        samples=cat.get("samples"),
    )
    return pred, index


def _append(parts: dict[str, list[np.ndarray]], key: str, value: np.ndarray) -> None:
    parts.setdefault(key, []).append(value)
