"""Which scores the loop computes every step, and that batching them changes nothing."""

from __future__ import annotations

import math

import pytest

from detectors.calibration import Calibration
from detectors.detector import FailureDetector
from sim.errors import SimError
from sim.gating.policies import Gated, GateInput, Policy, make_policy
from sim.loop.closed_loop import run_episode
from sim.loop.policy_setup import step_score_names
from tests.fakes.sim import ConstantVelocityPredictor, short


class ReadsEveryScore(Gated):
    """A user policy: the gate on TE, but it reads other scores too, and says so."""

    def __init__(self, score_name: str, threshold: float) -> None:
        super().__init__(score_name, threshold)
        self.required_scores = None  # every applicable score

    def _decide(self, inp: GateInput):
        if inp.scores is not None:
            assert {"TE", "NMaP", "APE_all"} <= set(inp.scores.names)
        return super()._decide(inp)


def policy(name: str):
    return make_policy(name, thresholds={"TE": 0.9}, score_names=("TE",), dt_s=0.1)


def test_step_score_names_are_what_the_policy_declares():
    assert step_score_names(policy("gated:TE"), recording=False) == ("TE",)
    assert step_score_names(policy("gated:TE"), recording=True) is None  # the recorder plots all
    for name in ("ungated", "fallback", "oracle", "random:0.2"):
        assert step_score_names(policy(name), recording=False) == ()
    assert step_score_names(ReadsEveryScore("TE", 0.9), recording=False) is None
    assert step_score_names(Policy(), recording=False) is None  # undeclared: every score


def test_a_policy_reading_a_score_it_did_not_declare_fails_loudly():
    """Declaring too little is an error the loop shows, not a silently wrong decision."""

    class Undeclared(Gated):
        def _decide(self, inp: GateInput):
            if inp.scores is not None:
                inp.scores["NMaP"]  # not computed: only TE was declared
            return super()._decide(inp)

    sc = short(duration_s=2.0)
    cal = Calibration(thresholds={"TE": 0.9}, rate=0.05, num_samples=0)
    with pytest.raises(Exception, match="NMaP"):
        run_episode(sc, 3, Undeclared("TE", 0.9), ConstantVelocityPredictor(), None, cal)


def test_no_predictor_only_for_policies_that_need_none():
    sc = short(duration_s=2.0)
    with pytest.raises(SimError, match="needs a predictor"):
        run_episode(sc, 3, policy("gated:TE"), None)
    res = run_episode(sc, 3, "ungated", None)
    assert res.steps > 10 and "online_samples" not in res.metrics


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
