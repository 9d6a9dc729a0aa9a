"""Corrupted data sets and checkpoints: one line each, never a traceback, never loaded as
something other than what was written (issue 14, items 5 and 9)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from predictors.checkpoint import load_net, save_checkpoint
from predictors.data.dataset import load_dataset
from predictors.data.synthetic import make_windows, write_dataset
from predictors.grip.model import GripConfig, GripNet
from tests.predictors.data.corruptions import (
    checkpoint_corruptions,
    checkpoint_outcome,
    dataset_corruptions,
    dataset_outcome,
)

COUNT = 120


@pytest.fixture(scope="module")
def good_data(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("data") / "good"
    write_dataset(folder, make_windows(episodes=2, scenes_per_episode=4, agents=(2, 5), seed=1))
    return folder


@pytest.fixture(scope="module")
def good_checkpoint(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("ckpt") / "good"
    net = GripNet(GripConfig(hidden=8, graph_feature=8, decoder_hidden=8, maneuver_hidden=8), 2)
    save_checkpoint(net, folder)
    return folder


def test_corrupt_data_sets(good_data: Path, tmp_path: Path) -> None:
    original, _ = load_dataset(good_data)
    results: dict[str, list[str]] = {}
    for i, (why, mutate) in enumerate(dataset_corruptions(COUNT, seed=5)):
        folder = tmp_path / f"c{i}"
        shutil.copytree(good_data, folder)
        mutate(folder)
        results.setdefault(dataset_outcome(folder, original), []).append(why)
    assert not results.get("crash"), results.get("crash")
    assert not results.get("wrong"), results.get("wrong")
    assert len(results.get("clean", [])) >= COUNT * 0.8


def test_corrupt_checkpoints(good_checkpoint: Path, tmp_path: Path) -> None:
    original = {k: v.clone() for k, v in load_net(good_checkpoint)[0].state().items()}
    results: dict[str, list[str]] = {}
    for i, (why, mutate) in enumerate(checkpoint_corruptions(COUNT, seed=5)):
        folder = tmp_path / f"c{i}"
        shutil.copytree(good_checkpoint, folder)
        mutate(folder)
        results.setdefault(checkpoint_outcome(folder, original), []).append(why)
    assert not results.get("crash"), results.get("crash")
    assert not results.get("wrong"), results.get("wrong")
    assert len(results.get("clean", [])) >= COUNT * 0.9


def test_nan_weights_refused_even_with_a_matching_hash(good_checkpoint, tmp_path) -> None:
    from predictors.base import PredictorError
    from tests.predictors.data.corruptions import _set_first, _tensor

    folder = tmp_path / "nan"
    shutil.copytree(good_checkpoint, folder)
    _tensor(_set_first(float("nan")))(folder)
    with pytest.raises(PredictorError, match="NaN or infinite"):
        load_net(folder)


def test_shipped_weights_still_load() -> None:
    from predictors.checkpoint import load_predictor
    from predictors.registry import default_weights_root

    for sub in ("ensemble", "edl"):
        load_predictor(default_weights_root() / sub)
