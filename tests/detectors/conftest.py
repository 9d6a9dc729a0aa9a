"""Synthetic per-data-set predictions whose uncertainty tracks their errors (for report tests)."""

import numpy as np
import pytest

from detectors.samples import EvalSet
from predictors.base import TF, Prediction, Z


def synthetic_set(
    name: str, m: int = 600, k: int = 5, shift: float = 0.0, seed: int = 0
) -> EvalSet:
    """M samples; a hidden difficulty per sample (larger under ``shift``) drives both the
    errors and the members' disagreement, so good scores exist but are not perfect."""
    rng = np.random.default_rng(seed)
    label = rng.integers(0, Z, m)
    difficulty = np.clip(rng.beta(1.5, 4.0, m) + shift * rng.random(m), 0, 1.5)
    t = np.arange(1, TF + 1) * 0.5
    heading = rng.uniform(-np.pi, np.pi, m)
    speed = rng.uniform(2, 12, m)
    future = np.stack(
        [
            np.cos(heading)[:, None] * speed[:, None] * t,
            np.sin(heading)[:, None] * speed[:, None] * t,
        ],
        -1,
    )  # (M, TF, 2)
    logits = np.zeros((k, m, Z))
    logits[:, np.arange(m), label] = 4.0 * (1.0 - difficulty)
    logits += rng.normal(size=(k, m, Z)) * (0.3 + 2.5 * difficulty)[None, :, None]
    logits += rng.normal(size=(1, m, Z)) * 1.2 * difficulty[None, :, None]  # shared confusion
    probs = np.exp(logits - logits.max(-1, keepdims=True))
    probs /= probs.sum(-1, keepdims=True)
    bias = rng.normal(size=(1, m, 1, 1, 2)) * (2.0 * difficulty)[None, :, None, None, None]
    spread = rng.normal(size=(k, m, 1, 1, 2)) * (1.5 * difficulty)[None, :, None, None, None]
    offsets = rng.normal(size=(1, 1, Z, 1, 2)) * 3.0
    ramp = (t / t[-1])[None, None, None, :, None]
    traj = (
        future[None, :, None]
        + (bias + spread + offsets * (np.arange(Z) != 0)[None, None, :, None, None]) * ramp
    )
    traj[:, np.arange(m), label] = future[None] + ((bias + spread)[:, :, 0] * ramp[:, :, 0])
    ens = Prediction(probs, traj, np.ones(m, bool), np.arange(m))
    evidence = (
        np.exp(np.clip(logits.mean(0, keepdims=True), -10, 6)) * (1.5 - difficulty)[None, :, None]
    )
    alpha = 1.0 + evidence
    edl = Prediction(
        alpha / alpha.sum(-1, keepdims=True), traj[:1], np.ones(m, bool), np.arange(m), alpha=alpha
    )
    return EvalSet(name=name, ensemble=ens, label=label, future=future, edl=edl)


@pytest.fixture
def make_set():
    return synthetic_set
