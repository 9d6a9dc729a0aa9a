"""Offline prediction metrics over flattened samples (maneuver accuracy, ADE/FDE).

Inputs are per-sample arrays of one model (``K`` members are averaged by the caller or
evaluated one by one): ``probs (M, Z)``, ``traj (M, Z, TF, 2)``, ``future (M, TF, 2)``,
``label (M,)`` with valid labels ``0 <= label < Z``.
"""

from __future__ import annotations

import numpy as np

from predictors.base import MANEUVERS, Z


def displacement(traj: np.ndarray, future: np.ndarray) -> np.ndarray:
    """L2 error per maneuver and step: ``(M, Z, TF, 2), (M, TF, 2) -> (M, Z, TF)`` metres."""
    return np.linalg.norm(traj - future[:, None], axis=-1)


def maneuver_metrics(
    probs: np.ndarray, traj: np.ndarray, future: np.ndarray, label: np.ndarray
) -> dict:
    """Accuracy, confusion matrix (rows true, columns predicted), ADE/FDE under the true
    maneuver and minADE/minFDE over the ``Z`` hypotheses, all in metres."""
    m = len(label)
    if m == 0:
        return {"samples": 0}
    err = displacement(traj, future)  # (M, Z, TF)
    idx = np.arange(m)
    true_err = err[idx, label]  # (M, TF)
    pred = probs.argmax(-1)
    confusion = np.zeros((Z, Z), dtype=np.int64)
    np.add.at(confusion, (label, pred), 1)
    return {
        "samples": int(m),
        "accuracy": float((pred == label).mean()),
        "confusion": confusion.tolist(),
        "confusion_labels": list(MANEUVERS),
        "ade_true_m": float(true_err.mean()),
        "fde_true_m": float(true_err[:, -1].mean()),
        "min_ade_m": float(err.mean(-1).min(-1).mean()),
        "min_fde_m": float(err[..., -1].min(-1).mean()),
    }


def ensemble_mean(probs: np.ndarray, traj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Member average: ``probs (K, M, Z) -> (M, Z)``, ``traj (K, M, Z, TF, 2) -> (M, Z, TF, 2)``."""
    return probs.mean(0), traj.mean(0)
