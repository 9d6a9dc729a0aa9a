"""Which scores the loop computes every step, and that batching them changes nothing."""

from __future__ import annotations

import math

from detectors.calibration import Calibration
from detectors.detector import FailureDetector
from sim.gating.policies import Gated, GateInput, make_policy
from sim.loop import run_episode, step_score_names
from tests.fakes.sim import ConstantVelocityPredictor, short


class ReadsEveryScore(Gated):
    """A user policy: the gate on TE, but it may read any score (the loop cannot know)."""

    def _decide(self, inp: GateInput):
        if inp.scores is not None:
            assert {"TE", "NMaP", "APE_all"} <= set(inp.scores.names)
        return super()._decide(inp)


def policy(name: str):
    return make_policy(name, thresholds={"TE": 0.9}, score_names=("TE",), dt_s=0.1)


def test_step_score_names():
    assert step_score_names(policy("gated:TE"), recording=False) == ("TE",)
    assert step_score_names(policy("gated:TE"), recording=True) is None  # the recorder plots all
    for name in ("ungated", "fallback", "oracle", "random:0.2"):
        assert step_score_names(policy(name), recording=False) == ()
    assert step_score_names(ReadsEveryScore("TE", 0.9), recording=False) is None


def test_policy_score_only_gives_the_metrics_of_every_score_every_step():
    """Scoring only TE per step (online detection batched) = every score every step."""
    sc = short(duration_s=5.0)
    cal = Calibration(thresholds={"TE": 0.9}, rate=0.05, num_samples=0)
    pred, det = ConstantVelocityPredictor(), FailureDetector()
    fast = run_episode(sc, 3, "gated:TE", pred, det, cal)
    every = run_episode(sc, 3, ReadsEveryScore("TE", 0.9), pred, det, cal)
    assert fast.metrics["online_samples"] > 0
    assert any(k.startswith("online_auroc_APE") for k in fast.metrics)
    for key, value in fast.metrics.items():
        other = every.metrics[key]
        assert value == other or (
            isinstance(value, float) and math.isnan(value) and math.isnan(other)
        ), key
