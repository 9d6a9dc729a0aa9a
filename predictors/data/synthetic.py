"""A small synthetic scene generator with known maneuver labels (tests, benchmarks, smoke runs).

Agents move as unicycles sampled at 2 Hz over ``TH + TF`` frames. Each gets a maneuver
(straight, left, right, stop) that starts at a random onset between 1.5 s before and 0.5 s
after the current frame, so the history carries a (sometimes weak) cue. This is not traffic:
it only exercises shapes, masks and learning, and gives the benchmark realistic tensor sizes.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from predictors.base import FRAME_DT_S, KINDS, TF, TH
from predictors.data.dataset import MANIFEST, SceneWindows, write_shard

_SPEED_MPS = np.array([9.0, 7.0, 7.0, 10.0, 4.0, 1.4])  # typical speed per kind
_TURN_RADIUS_M = np.array([10.0, 14.0, 14.0, 10.0, 6.0, 2.5])


def make_windows(
    episodes: int = 4,
    scenes_per_episode: int = 16,
    agents: tuple[int, int] = (3, 12),
    seed: int = 0,
    target_frac: float = 0.8,
) -> SceneWindows:
    """Generate ``episodes * scenes_per_episode`` scene windows.

    Args:
        episodes: number of episodes (the validation split is by episode).
        scenes_per_episode: windows per episode.
        agents: inclusive range of the agent count per scene.
        seed: RNG seed.
        target_frac: fraction of agents marked as training targets.

    Returns:
        Windows padded to ``agents[1]`` agents; ``label`` is the generating maneuver.
    """
    rng = np.random.default_rng(seed)
    s, n = episodes * scenes_per_episode, agents[1]
    t_all = (np.arange(TH + TF) - (TH - 1)) * FRAME_DT_S  # frame times, 0 = now
    count = rng.integers(agents[0], agents[1] + 1, size=s)
    mask = np.arange(n)[None] < count[:, None]
    kind = rng.integers(0, len(KINDS), size=(s, n))
    man = rng.integers(0, 4, size=(s, n))
    v0 = _SPEED_MPS[kind] * rng.uniform(0.6, 1.3, size=(s, n))
    onset = rng.uniform(-1.5, 0.5, size=(s, n))
    yaw0 = rng.uniform(-np.pi, np.pi, size=(s, n))
    xy0 = rng.uniform(-40, 40, size=(s, n, 2))

    active = np.clip((t_all[None, None] - onset[..., None]) / 1.0, 0.0, 1.0)  # ramp-in
    omega_turn = v0 / _TURN_RADIUS_M[kind]
    sign = np.select([man == 1, man == 2], [1.0, -1.0], 0.0)
    omega = sign[..., None] * omega_turn[..., None] * active  # (S, N, T)
    omega += rng.normal(0, 0.02, size=omega.shape)
    decel = np.where(man == 3, v0 / 2.5, 0.0)[..., None] * active
    speed = np.empty_like(omega)
    yaw = np.empty_like(omega)
    xy = np.empty((*omega.shape, 2))
    speed[..., 0], yaw[..., 0], xy[..., 0, :] = v0, yaw0, xy0
    for i in range(1, TH + TF):
        speed[..., i] = np.maximum(speed[..., i - 1] - decel[..., i] * FRAME_DT_S, 0.0)
        yaw[..., i] = yaw[..., i - 1] + omega[..., i] * FRAME_DT_S
        step = speed[..., i] * FRAME_DT_S
        xy[..., i, 0] = xy[..., i - 1, 0] + step * np.cos(yaw[..., i])
        xy[..., i, 1] = xy[..., i - 1, 1] + step * np.sin(yaw[..., i])
    yaw = np.arctan2(np.sin(yaw), np.cos(yaw))

    hist = np.concatenate((xy[:, :, :TH], yaw[:, :, :TH, None], speed[:, :, :TH, None]), -1)
    hist[..., :2] += rng.normal(0, 0.05, size=hist[..., :2].shape)
    valid = np.ones((s, n, TH), bool)
    late = rng.integers(0, TH, size=(s, n)) * (rng.random((s, n)) < 0.2)  # appeared late
    valid &= np.arange(TH)[None, None] >= late[..., None]
    valid &= mask[..., None]
    hist = np.where(valid[..., None], hist, 0.0)
    target = mask & (rng.random((s, n)) < target_frac)
    label = np.where(mask, man, -1)
    return SceneWindows(
        hist=hist.astype(np.float32),
        valid=valid,
        kind=np.where(mask, kind, 0).astype(np.int8),
        ids=np.tile(np.arange(n, dtype=np.int64), (s, 1)),
        agent_mask=mask,
        future=np.where(mask[..., None, None], xy[:, :, TH:], 0.0).astype(np.float32),
        future_valid=np.repeat(mask[..., None], TF, -1),
        label=label.astype(np.int8),
        route_maneuver=label.astype(np.int8),
        target=target,
        episode=np.repeat(np.arange(episodes, dtype=np.int32), scenes_per_episode),
        t_s=np.tile(np.arange(scenes_per_episode, dtype=np.float32) * 0.5, episodes),
    )


def write_dataset(out_dir: Path | str, windows: SceneWindows, shards: int = 2) -> dict:
    """Write ``windows`` as shards plus ``manifest.json`` (the ``predguard collect`` layout)."""
    out_dir = Path(out_dir)
    entries = []
    for i, part in enumerate(np.array_split(np.arange(windows.num_scenes), shards)):
        entries.append(write_shard(out_dir / f"shard_{i:04d}.npz", windows.subset(part)))
    manifest = {"source": "predictors.data.synthetic", "shards": entries}
    (out_dir / MANIFEST).write_text(json.dumps(manifest, indent=2))
    return manifest
