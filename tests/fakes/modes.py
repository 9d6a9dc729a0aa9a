"""Predictions with unnamed modes, another horizon and sampled trajectories (the shape of a
Trajectron++ or PGP output), for the tests of every consumer of the general Prediction."""

from __future__ import annotations

import numpy as np

from predictors.base import FRAME_DT_S, Prediction


def latent_prediction(
    xy: np.ndarray,
    velocity: np.ndarray,
    ids: np.ndarray,
    *,
    members: int = 1,
    modes: int = 10,
    horizon: int = 6,
    samples: int = 12,
    spread_m: float = 0.8,
    seed: int = 0,
    aligned: bool | None = None,
) -> Prediction:
    """``modes`` unnamed modes fanned out around constant velocity, plus ``samples`` draws.

    Mode ``z`` of every agent bends the constant-velocity path sideways by ``(z - (Z - 1) /
    2) * spread_m`` metres at the last frame (growing linearly), member ``k`` scales the
    speed by ``1 + 0.05 k``; the samples scatter (seeded) around the member's most probable
    mode. Probabilities decrease with ``|z - Z / 2|``, so the middle modes are the most likely.

    Args:
        xy: ``(N, 2)`` current positions, metres; velocity: ``(N, 2)`` m/s.
        ids: ``(N,)`` agent ids.
        aligned: passed as ``Prediction.aligned_modes``.
    """
    rng = np.random.default_rng(seed)
    n = xy.shape[0]
    t = np.arange(1, horizon + 1) * FRAME_DT_S  # (T,)
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    unit = np.where(speed[:, None] > 0, velocity / np.maximum(speed, 1e-9)[:, None], [1.0, 0.0])
    normal = np.stack([-unit[:, 1], unit[:, 0]], -1)  # (N, 2) left of the heading
    scale = 1.0 + 0.05 * np.arange(members)  # (K,)
    offset = (np.arange(modes) - (modes - 1) / 2) * spread_m  # (Z,)
    ramp = t / t[-1]  # (T,)
    traj = (
        xy[None, :, None, None, :]
        + scale[:, None, None, None, None]
        * velocity[None, :, None, None, :]
        * t[None, None, None, :, None]
        + offset[None, None, :, None, None]
        * ramp[None, None, None, :, None]
        * normal[None, :, None, None, :]
    )  # (K, N, Z, T, 2)
    weight = 1.0 / (1.0 + np.abs(np.arange(modes) - modes / 2))  # (Z,)
    probs = np.broadcast_to(weight / weight.sum(), (members, n, modes)).copy()
    top = np.argmax(probs, axis=-1)  # (K, N)
    best = traj[np.arange(members)[:, None], np.arange(n)[None, :], top]  # (K, N, T, 2)
    draws = best[:, :, None] + rng.normal(
        scale=0.3 * ramp[None, None, None, :, None], size=(members, n, samples, horizon, 2)
    )
    return Prediction(
        probs=probs,
        traj=traj,
        valid=np.ones(n, bool),
        ids=np.asarray(ids, dtype=np.int64),
        source="latent-test",
        mode_names=None,
        samples=draws,
        aligned_modes=aligned,
    )
