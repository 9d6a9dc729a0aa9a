"""Provenance records: versions, inference, scenario and weights hashes, in sweep cells and
the collect manifest (``run --json`` and recordings: tests/sim/loop/test_closed_loop.py)."""

from __future__ import annotations

import hashlib
import json

from predictors import registry
from scenarios.loader import load_scenario
from sim.experiments.provenance import PACKAGES, provenance, recording_properties
from tests.fakes.sim import ConstantVelocityPredictor


class SaysHowItInfers(ConstantVelocityPredictor):
    inference = "native/test"


def test_provenance_record():
    sc = load_scenario("sumo_cross", shift_level=0.5)
    model = registry.model_dir("grip")
    prov = provenance(sc, SaysHowItInfers(), model, registry.weights_root(model))
    assert set(prov["versions"]) == {"python", *PACKAGES}
    assert prov["inference"] == "native/test"
    assert provenance(sc, ConstantVelocityPredictor())["inference"] == "unknown"
    assert provenance(sc)["inference"] == "none"
    # the weights: every weight file by name, the hash of its bytes
    assert set(prov["weights_sha256"]) == {"config.json", "weights.safetensors"}
    raw = (model / "weights.safetensors").read_bytes()
    assert prov["weights_sha256"]["weights.safetensors"] == hashlib.sha256(raw).hexdigest()
    cal = (registry.weights_root(model) / "calibration.json").read_bytes()
    assert prov["calibration_sha256"] == hashlib.sha256(cal).hexdigest()
    # the resolved scenario: same spec, same hash; another level, another hash
    again = load_scenario("sumo_cross", shift_level=0.5)
    assert provenance(again)["scenario_sha256"] == prov["scenario_sha256"]
    assert provenance(load_scenario("sumo_cross"))["scenario_sha256"] != prov["scenario_sha256"]
    assert prov["git_commit"] is None or len(prov["git_commit"]) == 40
    props = recording_properties(prov)
    assert props["inference"] == "native/test" and json.loads(props["provenance"]) == prov
    json.dumps(prov, allow_nan=False)  # strict JSON


def test_the_scenario_hash_ignores_where_the_file_was_read_from():
    from scenarios.loader import load_scenario
    from sim.experiments.provenance import scenario_sha256

    sc = load_scenario("sumo_cross", shift_level=0.5)
    moved = sc.model_copy(update={"source": "/elsewhere/sumo_cross.toml"})
    assert scenario_sha256(moved) == scenario_sha256(sc)
    assert scenario_sha256(load_scenario("sumo_cross", shift_level=1.0)) != scenario_sha256(sc)
