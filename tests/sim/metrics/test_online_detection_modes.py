"""Online detection on other horizons, and its refusal of unnamed modes."""

from __future__ import annotations

import numpy as np
import pytest

from detectors.detector import FailureDetector
from predictors.base import FRAME_DT_S, Prediction
from sim.errors import SimError
from sim.metrics.online_detection import OnlineDetection
from sim.metrics.ssm import Track
from tests.fakes.modes import latent_prediction


def tracks_of(ids: list[int], steps: int, dt: float) -> dict[int, Track]:
    """Straight tracks along +x at 8 m/s from x = 0, agent ``a`` at y = 4 a."""
    t = np.arange(steps) * dt
    zeros = np.zeros(steps)
    return {
        a: Track(
            a,
            0,
            t,
            np.stack([8.0 * t, np.full(steps, 4.0 * a)], 1),
            zeros,
            zeros + 8.0,
            zeros,
            4.5,
            1.8,
        )
        for a in ids
    }


def exact(ids: np.ndarray, t_s: float, horizon: int, miss_m: float = 0.0) -> Prediction:
    """Two members, four maneuvers, every one on the tracks of ``tracks_of`` (8 m/s along
    +x, y = 4 id), the straight one likeliest; ``miss_m`` shifts every point along y."""
    n = ids.size
    t = t_s + np.arange(1, horizon + 1) * FRAME_DT_S
    path = np.stack([8.0 * t[None].repeat(n, 0), np.repeat(4.0 * ids[:, None], horizon, 1)], -1)
    traj = np.broadcast_to(path[None, :, None], (2, n, 4, horizon, 2)).copy()
    traj[..., 1] += miss_m
    probs = np.broadcast_to(np.array([0.7, 0.1, 0.1, 0.1]), (2, n, 4)).copy()
    return Prediction(probs, traj, np.ones(n, bool), ids)


def test_a_longer_horizon_scores_its_ade_over_all_its_frames():
    dt, ids = 0.1, np.array([1, 2])
    det = OnlineDetection(FailureDetector(["TE"]))
    for i in range(5):
        det.add(i * dt, exact(ids, i * dt, horizon=10, miss_m=0.5), None, np.ones(2, bool))
    # 5 s of future needed: only the steps whose 10 frames are all on the tracks count
    res = det.finish(tracks_of([1, 2], 60, dt), dt)
    assert res["online_samples"] == 10
    assert res["online_error_rate"] == 0.0  # straight and predicted straight
    assert res["online_ade_m"] == pytest.approx(0.5)
    short = OnlineDetection(FailureDetector(["TE"]))
    short.add(0.0, exact(ids, 0.0, horizon=10), None, np.ones(2, bool))
    assert short.finish(tracks_of([1, 2], 45, dt), dt)["online_samples"] == 0  # 4.4 s < 5 s


def test_unnamed_modes_and_mixed_horizons_are_refused():
    det = OnlineDetection(FailureDetector(["DE"]))
    pred = latent_prediction(np.zeros((1, 2)), np.array([[8.0, 0.0]]), np.array([1]))
    with pytest.raises(SimError, match="predicts 10 other modes"):
        det.add(0.0, pred, None, np.ones(1, bool))
    det.add(0.0, exact(np.array([1]), 0.0, horizon=6), None, np.ones(1, bool))
    with pytest.raises(SimError, match="8-frame prediction after 6-frame ones"):
        det.add(0.1, exact(np.array([1]), 0.1, horizon=8), None, np.ones(1, bool))
