"""Fixtures of the predictor tests (the helpers live in tests.fakes.predictors)."""

from __future__ import annotations

import pytest

from predictors.data.synthetic import make_windows
from predictors.grip.train import TrainConfig, train
from tests.fakes.predictors import SMALL


@pytest.fixture(scope="session")
def windows():
    return make_windows(episodes=6, scenes_per_episode=12, agents=(3, 9), seed=3)


@pytest.fixture(scope="session")
def trained(windows):
    """A K=3 ensemble trained for 3 epochs (seconds)."""
    cfg = TrainConfig(members=3, epochs=3, stage1_epochs=1, seed=1, threads=1, arch=SMALL)
    net, metrics = train(windows, cfg, progress=False)
    return net, metrics
