"""The on-disk data-set format: round trip, padding, and one-line errors for bad directories."""

from __future__ import annotations

import json

import numpy as np
import pytest

from predictors.base import TF, TH, F, PredictorError
from predictors.data.dataset import (
    MANIFEST,
    SHARD_ARRAYS,
    SceneWindows,
    load_dataset,
    manifest_hash,
    write_shard,
)


def windows(scenes: int, agents: int, seed: int = 0) -> SceneWindows:
    rng = np.random.default_rng(seed)
    target = rng.random((scenes, agents)) < 0.5
    return SceneWindows(
        hist=rng.normal(size=(scenes, agents, TH, F)).astype(np.float32),
        valid=np.ones((scenes, agents, TH), bool),
        kind=rng.integers(0, 6, (scenes, agents)).astype(np.int8),
        ids=np.arange(scenes * agents).reshape(scenes, agents),
        agent_mask=np.ones((scenes, agents), bool),
        future=rng.normal(size=(scenes, agents, TF, 2)).astype(np.float32),
        future_valid=np.ones((scenes, agents, TF), bool),
        label=rng.integers(0, 4, (scenes, agents)).astype(np.int8),
        route_maneuver=np.full((scenes, agents), -1, np.int8),
        target=target,
        episode=np.zeros(scenes, np.int32),
        t_s=np.arange(scenes, dtype=np.float32),
    )


def write_dir(tmp_path, parts: list[SceneWindows]) -> dict:
    entries = [write_shard(tmp_path / f"episode_{i:05d}.npz", w) for i, w in enumerate(parts)]
    manifest = {"shards": entries}
    (tmp_path / MANIFEST).write_text(json.dumps(manifest))
    return manifest


def test_round_trip_pads_agents_and_keeps_counts(tmp_path):
    a, b = windows(3, 4, seed=1), windows(2, 7, seed=2)
    manifest = write_dir(tmp_path, [a, b])
    got, read = load_dataset(tmp_path, verify_hash=True)
    assert got.num_scenes == 5 and got.agent_mask.shape == (5, 7)
    assert got.num_samples == a.num_samples + b.num_samples
    np.testing.assert_array_equal(got.hist[:3, :4], a.hist)
    assert not got.agent_mask[:3, 4:].any() and (got.label[:3, 4:] == -1).all()
    assert manifest_hash(read) == manifest_hash(manifest)
    scene = got.scene(0)
    scene.validate()
    assert scene.num_agents == 4


def test_missing_manifest_is_one_line(tmp_path):
    with pytest.raises(PredictorError, match="no manifest.json") as err:
        load_dataset(tmp_path)
    assert "\n" not in str(err.value)


def test_shard_that_does_not_match_the_manifest(tmp_path):
    manifest = write_dir(tmp_path, [windows(3, 4)])
    manifest["shards"][0]["num_samples"] += 1
    (tmp_path / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(PredictorError, match="the manifest says"):
        load_dataset(tmp_path)


def test_corrupted_shard_fails_the_hash_check(tmp_path):
    write_dir(tmp_path, [windows(3, 4)])
    other = windows(3, 4, seed=9)
    np.savez_compressed(
        tmp_path / "episode_00000.npz", **{k: getattr(other, k) for k in SHARD_ARRAYS}
    )
    with pytest.raises(PredictorError, match="SHA-256"):
        load_dataset(tmp_path, verify_hash=True)
