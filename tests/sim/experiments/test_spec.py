"""The run factory: RunSpec resolves scenarios, build_components finds predictors by family."""

from __future__ import annotations

import pytest

from predictors import registry
from sim.errors import SimError
from sim.experiments.spec import RunSpec, build_components


def test_scenario_at_applies_level_axes_and_overrides():
    spec = RunSpec("sumo_cross", shift_axes=("sensing",), overrides={"duration_s": 7.0})
    sc = spec.scenario_at(1.0)
    assert sc.shift_level == 1.0 and tuple(sc.shift_axes) == ("sensing",)
    assert sc.episode.duration_s == 7.0
    assert sc.behavior == RunSpec("sumo_cross").scenario_at(0.0).behavior  # sensing only


def test_families_from_the_registry():
    edl = build_components(RunSpec("sumo_cross", predictor="grip_edl"), need_calibration=True)
    assert edl.predictor.name == "grip_edl"
    assert edl.model_dir == registry.model_dir("grip_edl")
    assert edl.calibration_dir == registry.default_weights_root()  # the root's calibration
    assert edl.calibration is not None and "TE_edl" in edl.calibration.thresholds
    kin = build_components(RunSpec("sumo_cross", predictor="kinematic"), need_calibration=False)
    assert kin.model_dir is None and kin.calibration is None


def test_bad_predictor_choices_are_one_line():
    with pytest.raises(SimError, match="unknown predictor 'nope'.*grip_edl.*module:attr"):
        build_components(RunSpec("sumo_cross", predictor="nope"), need_calibration=False)
    with pytest.raises(SimError, match="has no weights"):
        build_components(
            RunSpec("sumo_cross", predictor="kinematic", weights="x"), need_calibration=False
        )
    with pytest.raises(SimError, match="need --calibration"):
        build_components(RunSpec("sumo_cross", predictor="kinematic"), need_calibration=True)
    with pytest.raises(SimError, match="cannot load predictor"):
        build_components(RunSpec("sumo_cross", predictor="no_mod:X"), need_calibration=False)


@pytest.mark.parametrize("family", ["trajectron", "pgp"])
def test_a_family_with_its_own_calibration_is_gated_by_it(family):
    built = build_components(RunSpec("sumo_cross", predictor=family), need_calibration=True)
    assert built.calibration_dir == registry.model_dir(family)
    assert "meanAPE" in built.calibration.thresholds and "TE" not in built.calibration.thresholds


def test_thresholds_of_another_model_are_refused(tmp_path):
    """A family never runs on thresholds calibrated for another (before: PGP silently took
    the root's GRIP+++ thresholds; GRIP+++ those of any folder passed as --calibration)."""
    import shutil

    from detectors.base import DetectorError

    root = tmp_path / "weights"
    shutil.copytree(registry.default_weights_root(), root)
    (root / "pgp" / "calibration.json").unlink()  # no PGP calibration: not the root's either
    with pytest.raises(DetectorError, match="thresholds of ensemble/edl, not of the model"):
        build_components(RunSpec("sumo_cross", predictor="pgp", weights=str(root)), True)
    other = str(root / "trajectron")
    with pytest.raises(DetectorError, match="not of the model in"):
        build_components(RunSpec("sumo_cross", predictor="grip", calibration=other), True)
