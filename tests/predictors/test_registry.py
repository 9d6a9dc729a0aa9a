"""The predictor registry: families by name, the weights root's layout, one-line errors."""

from __future__ import annotations

import shutil

import pytest

from predictors import registry
from predictors.base import PredictorError


def test_shipped_families_load_from_the_shipped_root():
    assert registry.load("grip").name == "grip_ens5"
    assert registry.load("grip_edl").name == "grip_edl"
    assert registry.load("kinematic").name == "kinematic"
    assert {"grip", "grip_edl", "kinematic"} <= set(registry.families())


def test_model_dir_takes_a_root_or_the_model_folder(tmp_path):
    root = registry.default_weights_root()
    ens = registry.model_dir("grip", root)
    assert ens == root / "ensemble"
    assert registry.model_dir("grip", ens) == ens  # the folder itself holds config.json
    assert registry.model_dir("kinematic") is None
    assert registry.weights_root(ens) == root  # calibration.json sits beside the family folders
    shutil.copytree(ens, tmp_path / "ensemble")
    with pytest.raises(PredictorError, match="no grip_edl checkpoint"):
        registry.model_dir("grip_edl", tmp_path)


def test_unknown_names_and_broken_entry_points_are_one_line_errors():
    with pytest.raises(PredictorError, match="unknown predictor 'nope'; known: .*grip"):
        registry.load("nope")
    registry.register("broken_test_family", "predictors.no_such_module:load", None)
    try:
        with pytest.raises(PredictorError, match="cannot load predictors.no_such_module:load"):
            registry.load("broken_test_family")
    finally:
        registry._FAMILIES.pop("broken_test_family")


def test_calibration_dir_is_the_models_own_else_the_roots():
    root = registry.default_weights_root()
    assert registry.calibration_dir(root / "ensemble") == root
    assert registry.calibration_dir(root / "edl") == root
    for family in ("trajectron", "pgp"):
        assert registry.calibration_dir(root / family) == root / family
