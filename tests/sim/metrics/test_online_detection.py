"""Online detection: predictions kept and scored in batches equal scoring every step."""

from __future__ import annotations

import numpy as np

from detectors.detector import FailureDetector
from predictors.base import TF, Prediction, Z
from sim.metrics.online_detection import OnlineDetection
from sim.metrics.ssm import Track


def random_pred(rng, n: int, ids: np.ndarray, k: int = 3) -> Prediction:
    probs = rng.dirichlet(np.ones(Z), size=(k, n)).astype(np.float32)
    traj = rng.normal(scale=2.0, size=(k, n, Z, TF, 2)).astype(np.float32)
    return Prediction(probs, traj, np.ones(n, bool), ids.astype(np.int64))


def tracks_of(ids: list[int], steps: int, dt: float) -> dict[int, Track]:
    """Straight tracks along +x at 8 m/s, each agent offset in y."""
    t = np.arange(steps) * dt
    out = {}
    for a in ids:
        xy = np.stack([8.0 * t, np.full(steps, 4.0 * a)], axis=1)
        out[a] = Track(
            agent_id=a,
            kind=0,
            t=t,
            xy=xy,
            heading=np.zeros(steps),
            speed=np.full(steps, 8.0),
            accel=np.zeros(steps),
            length_m=4.5,
            width_m=1.8,
        )
    return out


def test_batched_scoring_equals_scores_given_every_step():
    rng = np.random.default_rng(3)
    dt, steps, det = 0.1, 60, FailureDetector()
    ids = [1, 2, 3, 4]
    given, batched = OnlineDetection(det), OnlineDetection(det, batch_agents=25)
    for i in range(steps):
        n = int(rng.integers(0, 5))
        pred = random_pred(rng, n, rng.permutation(ids)[:n])
        relevant = rng.random(n) < 0.5
        given.add(i * dt, pred, det.score(pred), relevant)
        batched.add(i * dt, pred, None, relevant)
        pred.traj[...] = np.nan  # a predictor may reuse its buffers: the copies are kept
    assert batched._pending_agents < 25  # flushed along the way
    tracks = tracks_of(ids, steps + 40, dt)
    a, b = given.finish(tracks, dt), batched.finish(tracks, dt)
    assert a["online_samples"] > 50
    assert a.keys() == b.keys()
    for key, value in a.items():
        assert value == b[key] or (np.isnan(value) and np.isnan(b[key])), key
