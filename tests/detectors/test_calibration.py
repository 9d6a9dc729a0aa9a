"""Calibration: hits its false-alarm rate, round-trips to JSON, fails clearly."""

import json

import numpy as np
import pytest

from detectors.base import DetectorError
from detectors.calibration import CALIBRATION_FILE, calibrate, load_calibration, weights_hash


@pytest.mark.parametrize("rate", [0.01, 0.05, 0.2])
def test_hits_false_alarm_rate_on_held_out_data(rate):
    rng = np.random.default_rng(0)
    m = 20000
    cal = calibrate({"g": rng.gamma(2.0, size=m), "n": rng.normal(size=m)}, rate=rate)
    assert cal.num_samples == m
    held_g, held_n = rng.gamma(2.0, size=m), rng.normal(size=m)
    sigma = np.sqrt(rate * (1 - rate) / m)
    for name, held in (("g", held_g), ("n", held_n)):
        achieved = (held > cal.thresholds[name]).mean()
        # calibration-set quantile error plus held-out sampling error: well within 5 sigma
        assert abs(achieved - rate) < 5 * np.sqrt(2) * sigma
        assert cal.achieved[name] <= rate


def test_round_trip_and_hash(tmp_path):
    (tmp_path / "ensemble").mkdir()
    (tmp_path / "ensemble" / "model.safetensors").write_bytes(b"weights")
    h = weights_hash(tmp_path)
    cal = calibrate({"TE": np.linspace(0, 1, 101)}, rate=0.05, weights_hash=h, data=("d",))
    path = cal.save(tmp_path)
    assert path.name == CALIBRATION_FILE
    assert weights_hash(tmp_path) == h  # the calibration file is not part of the hash
    raw = json.loads(path.read_text())
    assert raw["rate"] == 0.05 and raw["num_samples"] == 101 and raw["scores"] == ["TE"]
    assert raw["weights_hash"] == h
    back = load_calibration(tmp_path)
    assert back.thresholds == cal.thresholds and back.data == ("d",)
    (tmp_path / "ensemble" / "model.safetensors").write_bytes(b"other")
    with pytest.raises(DetectorError, match="belongs to other weights"):
        load_calibration(tmp_path)


def test_missing_calibration_is_one_clear_line(tmp_path):
    with pytest.raises(DetectorError) as err:
        load_calibration(tmp_path)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg == (
        f"weights at {tmp_path} have no calibration.json; "
        f"run `predguard calibrate --weights {tmp_path} DATA`"
    )


def test_bad_inputs(tmp_path):
    with pytest.raises(DetectorError, match="rate"):
        calibrate({"TE": np.ones(3)}, rate=1.5)
    with pytest.raises(DetectorError, match="same"):
        calibrate({"TE": np.ones(3), "DE": np.ones(4)})
    (tmp_path / CALIBRATION_FILE).write_text("{not json")
    with pytest.raises(DetectorError, match="not a valid calibration file"):
        load_calibration(tmp_path)


def test_gate_section_round_trip_and_backward_compatible(tmp_path):
    from detectors.calibration import GateCalibration

    (tmp_path / "model.safetensors").write_bytes(b"weights")
    h = weights_hash(tmp_path)
    cal = calibrate({"TE": np.linspace(0, 1, 101), "DE": np.linspace(0, 2, 101)}, weights_hash=h)
    old = load_calibration(cal.save(tmp_path).parent)  # no gate section: loads as before
    assert old.gate is None and old.policy_thresholds() == cal.thresholds
    assert "gate" not in json.loads((tmp_path / CALIBRATION_FILE).read_text())
    gate = GateCalibration(
        thresholds={"TE": 1.25},
        rate=0.05,
        achieved={"TE": 0.049},
        steps=1200,
        relevant_steps=1100,
        episodes=2,
        seeds=(1000, 1001),
        scenario="sumo_cross@0",
    )
    cal.with_gate(gate).save(tmp_path)
    back = load_calibration(tmp_path)
    assert back.gate == gate
    assert back.thresholds == cal.thresholds  # per-agent thresholds kept
    # the gate threshold wins where there is one, the per-agent one elsewhere
    assert back.policy_thresholds() == {"TE": 1.25, "DE": cal.thresholds["DE"]}
    raw = json.loads((tmp_path / CALIBRATION_FILE).read_text())
    assert raw["gate"]["seeds"] == [1000, 1001] and raw["gate"]["steps"] == 1200
    (tmp_path / "model.safetensors").write_bytes(b"other")  # the hash check still applies
    with pytest.raises(DetectorError, match="belongs to other weights"):
        load_calibration(tmp_path)


def test_covers_the_model_folder_itself_or_a_roots_grip_models(tmp_path):
    from detectors.calibration import covers

    root = tmp_path / "w"
    for name in ("ensemble", "edl", "pgp"):
        (root / name).mkdir(parents=True)
        (root / name / "config.json").write_text("{}")
    assert covers(root, root / "ensemble") and covers(root, root / "edl")
    assert not covers(root, root / "pgp")  # another family keeps its own calibration
    assert covers(root / "pgp", root / "pgp")
    assert not covers(root / "pgp", root / "ensemble")
    assert not covers(root / "ensemble", root / "ensemble" / "x")  # a model is no root
    assert not covers(tmp_path / "elsewhere", root / "ensemble")
