"""Shared fixtures: a tiny synthetic data set and a briefly trained ensemble."""

from __future__ import annotations

import numpy as np
import pytest

from predictors.base import PredictionInput
from predictors.grip import GripConfig
from predictors.synthetic import make_windows
from predictors.train import TrainConfig, train

SMALL = GripConfig(hidden=16, graph_feature=32, decoder_hidden=16, maneuver_hidden=16)


@pytest.fixture(scope="session")
def windows():
    return make_windows(episodes=6, scenes_per_episode=12, agents=(3, 9), seed=3)


@pytest.fixture(scope="session")
def trained(windows):
    """A K=3 ensemble trained for 3 epochs (seconds)."""
    cfg = TrainConfig(members=3, epochs=3, stage1_epochs=1, seed=1, threads=1, arch=SMALL)
    net, metrics = train(windows, cfg, progress=False)
    return net, metrics


def scene_input(n: int = 8, seed: int = 0) -> PredictionInput:
    """One synthetic scene of ``n`` agents as a PredictionInput."""
    w = make_windows(episodes=1, scenes_per_episode=1, agents=(n, n), seed=seed)
    return w.scene(0)


def transform_input(inp: PredictionInput, angle: float, shift: np.ndarray) -> PredictionInput:
    """Rotate the whole scene by ``angle`` about the origin, then translate by ``shift``."""
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    hist = inp.hist.astype(np.float64).copy()
    hist[..., :2] = hist[..., :2] @ rot.T + shift
    hist[..., 2] = np.arctan2(np.sin(hist[..., 2] + angle), np.cos(hist[..., 2] + angle))
    hist = np.where(inp.valid[..., None], hist, 0.0).astype(np.float32)
    return PredictionInput(hist=hist, valid=inp.valid, kind=inp.kind, ids=inp.ids)
