"""Policies get the gate-level threshold when the calibration has one, else the per-agent one."""

import numpy as np

from detectors.base import Scores
from detectors.calibration import Calibration, GateCalibration
from sim.gating.policies import GateInput
from sim.loop.policy_setup import resolve_policy
from tests.fakes.sim import scene


def _cal(gate: dict | None) -> Calibration:
    g = None if gate is None else GateCalibration(thresholds=gate, rate=0.05)
    return Calibration({"TE": 0.5, "DE": 0.4}, rate=0.05, num_samples=10, gate=g)


def test_gated_policy_uses_gate_threshold_when_present():
    snap = scene(0.0, 0.0, 10.0, [(20.0, 0.0, 0.0, 10.0)])
    scores = Scores(ids=np.array([1]), values={"TE": np.array([0.8]), "DE": np.array([0.8])})
    inp = GateInput(0.0, snap, None, scores, np.array([True]))

    per_agent = resolve_policy("gated:TE", _cal(None), 0.1, 1.0)
    assert per_agent.gate.threshold == 0.5
    per_agent.reset(0)
    assert per_agent.decide(inp).fallback  # 0.8 > 0.5

    gated = resolve_policy("gated:TE", _cal({"TE": 1.0}), 0.1, 1.0)
    assert gated.gate.threshold == 1.0
    gated.reset(0)
    d = gated.decide(inp)
    assert not d.fallback and d.threshold == 1.0  # 0.8 <= 1.0: no alarm at the gate level

    other = resolve_policy("gated:DE", _cal({"TE": 1.0}), 0.1, 1.0)
    assert other.gate.threshold == 0.4  # no gate threshold for DE: the per-agent one
