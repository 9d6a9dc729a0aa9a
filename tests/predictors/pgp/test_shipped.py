"""The shipped pgp weights load, and shipping them leaves the GRIP+++ calibration valid."""

from __future__ import annotations

import shutil

from detectors.calibration import load_calibration, weights_hash
from predictors import registry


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
