"""Small real stand-ins for the predictor tests: a tiny GRIP+++ config and synthetic scenes."""

from __future__ import annotations

import numpy as np

from predictors.base import PredictionInput
from predictors.data.synthetic import make_windows
from predictors.grip.model import GripConfig

SMALL = GripConfig(hidden=16, graph_feature=32, decoder_hidden=16, maneuver_hidden=16)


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
