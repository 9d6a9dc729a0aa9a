"""The shipped pgp weights load, and shipping them leaves the GRIP+++ calibration valid."""

from __future__ import annotations

import shutil

import pytest
import torch

from detectors.calibration import load_calibration, weights_hash
from predictors import registry
from predictors.base import PredictorError


def test_shipped_weights_load_unbound():
    pred = registry.load("pgp")
    assert pred.members == 5 and pred.cfg.clusters == 10 and pred.graph is None


def test_another_family_beside_the_calibrated_ones_keeps_the_hash(tmp_path):
    root = registry.default_weights_root()
    load_calibration(root)  # the shipped calibration still matches its weights
    for name in ("ensemble", "edl", "calibration.json"):
        src = root / name
        if src.is_dir():
            shutil.copytree(src, tmp_path / name)
        else:
            shutil.copy(src, tmp_path / name)
    before = weights_hash(tmp_path)
    shutil.copytree(root / "pgp", tmp_path / "pgp")
    assert weights_hash(tmp_path) == before
    (tmp_path / "edl" / "config.json").write_text("{}")
    assert weights_hash(tmp_path) != before


def test_shipped_weights_load_unchanged_through_the_shared_reader():
    """The shipped checkpoint (the 12-17 evening retrain) records ``weights_sha256`` of its
    weights file and loads tensor for tensor as written."""
    from safetensors.torch import load_file

    from predictors.data.dataset import file_sha256
    from predictors.pgp.checkpoint import load_net

    shipped = registry.default_weights_root() / "pgp"
    net, cfg = load_net(shipped)
    raw = load_file(str(shipped / "weights.safetensors"))
    assert set(raw) == set(net.state()) and cfg["members"] == 5
    assert cfg["weights_sha256"] == file_sha256(shipped / "weights.safetensors")
    assert cfg["training"]["grad_clip"] == 5.0  # trained with per-member clipping
    assert all(t.dtype == torch.float32 and torch.equal(net.state()[n], t) for n, t in raw.items())


def test_a_corrupt_copy_of_the_shipped_weights_is_refused(tmp_path):
    from predictors.pgp.checkpoint import load_predictor
    from tests.predictors.data.corruptions import _set_first, _tensor

    folder = tmp_path / "pgp"
    shutil.copytree(registry.default_weights_root() / "pgp", folder)
    _tensor(_set_first(float("inf")), rehash=False)(folder)
    with pytest.raises(PredictorError, match="NaN or infinite"):
        load_predictor(folder)
