"""Conformal gate calibration: step failure labels, one draw per episode, the thresholds and
the held-out rates by hand, and ``calibrate-gate --target`` on short real rollouts."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from detectors.calibration import load_calibration
from detectors.conformal import conformal_threshold
from sim.errors import SimError
from sim.experiments.gate_calibration import EpisodeMaxima
from sim.experiments.gate_conformal import (
    conformal_thresholds,
    draws,
    finite_threshold,
    holdout_rates,
    step_labels,
)
from sim.seeding import episode_rng

SHIPPED = Path(__file__).resolve().parents[3] / "predictors" / "weights"


def test_step_labels_by_hand():
    dt = 0.1
    samples = {  # (t, id): wrong, ade
        "t": np.array([0.0, 0.0, 0.1, 0.1, 0.2, 0.3]),
        "id": np.array([1, 2, 1, 2, 1, 1]),
        "wrong": np.array([False, False, False, True, False, False]),
        "ade": np.array([0.5, 0.4, 0.6, 0.3, 2.5, 0.1]),
    }
    times = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    watched = [
        np.array([1, 2]),  # both judged, both fine -> 0
        np.array([1, 2]),  # agent 2's maneuver wrong -> 1
        np.array([1]),  # ADE 2.5 > 2 -> 1
        np.array([1, 2]),  # agent 2 not judged, agent 1 fine -> -1
        np.array([], np.int64),  # nobody watched -> -1
        np.array([7]),  # no sample at all -> -1
    ]
    labels = step_labels(times, watched, samples, ade_m=2.0, dt_s=dt)
    assert labels.tolist() == [0, 1, 1, -1, -1, -1]
    assert step_labels(times, watched, samples, ade_m=3.0, dt_s=dt).tolist()[2] == 0


def episode(seed: int, stat: list[float], gated: list[int], task: list[int]) -> EpisodeMaxima:
    v = np.array(stat, float)
    return EpisodeMaxima(
        seed,
        {"TE": v, "task:TE": v - 1.0},
        v.size,
        v.size,
        times=np.arange(v.size) * 0.1,
        labels={"gated": np.array(gated, np.int8), "task": np.array(task, np.int8)},
    )


def test_one_draw_per_episode_and_the_thresholds():
    rng = np.random.default_rng(0)
    eps = []
    for s in range(30):
        lab = rng.integers(-1, 2, 12)
        eps.append(episode(100 + s, list(rng.normal(size=12)), list(lab), list(lab)))
    picks = draws(eps, "false-alarm")
    for e, i in zip(eps, picks["gated"], strict=True):
        ok = np.flatnonzero(e.labels["gated"] == 0)
        rng_e = episode_rng(e.seed, "conformal_draw")
        assert i == (int(ok[rng_e.integers(ok.size)]) if ok.size else None)
    assert draws(eps, "false-alarm") == picks  # deterministic per seed
    th, n, skipped = conformal_thresholds(eps, ["TE", "task:TE"], 0.1, "false-alarm")
    chosen = [e.maxima["TE"][i] for e, i in zip(eps, picks["gated"], strict=True) if i is not None]
    assert n["TE"] == len(chosen) and not skipped
    assert th["TE"] == conformal_threshold(np.array(chosen), 0.1, "false-alarm")
    # too few episodes for the bound: an error for SCORE, a note for task:SCORE
    few = eps[:3]
    with pytest.raises(SimError, match="TE: a false-alarm bound of 0.1 needs at least 9"):
        conformal_thresholds(few, ["TE"], 0.1, "false-alarm")
    _, _, skipped = conformal_thresholds(few, ["task:TE"], 0.1, "false-alarm")
    assert "task:TE" in skipped
    assert finite_threshold(-math.inf) == np.finfo(float).min


def test_holdout_rates_by_hand():
    a = episode(1, [0.0, 1.0, 2.0, 3.0], [0, 0, 1, 1], [0, -1, -1, 1])
    b = episode(2, [5.0, 0.0, 0.0, 0.0], [0, 0, 0, -1], [-1, -1, -1, -1])
    r = holdout_rates([a, b], {"TE": 1.5, "task:TE": 1.5})["TE"]
    # a: non-failures 0, 1 -> no alarm (0/2); b: 5, 0, 0 -> 1/3: per-episode mean 1/6
    assert r["false_alarm"] == pytest.approx((0 + 1 / 3) / 2) and r["false_alarm_episodes"] == 2
    assert r["false_alarm_pooled"] == pytest.approx(1 / 5)
    # failures only in a: 2, 3 both above 1.5 -> miss 0
    assert r["miss"] == 0.0 and r["miss_episodes"] == 1
    assert r["alarm"] == pytest.approx(3 / 8)
    t = holdout_rates([a, b], {"task:TE": 1.5})["task:TE"]  # values - 1: 2.0 on a's last
    assert t["false_alarm"] == 0.0 and t["miss"] == 0.0 and t["false_alarm_episodes"] == 1


def test_calibrate_gate_conformal_on_gated_rollouts(tmp_path, capsys):
    """Two 6 s episodes driven by gated:TE with the shipped gate thresholds, bound 0.5 (n >=
    1), held out on two more seeds; the JSON and the stored section agree, the held-out
    rates are recomputed from fresh rollouts of those seeds."""
    from sim.cli.app import main
    from sim.experiments.gate_calibration import Rollouts, collect_episode
    from sim.experiments.spec import RunSpec

    weights = tmp_path / "weights"
    shutil.copytree(SHIPPED, weights)
    args = ["calibrate-gate", "--weights", str(weights), "sumo_cross", "--episodes", "2"]
    args += ["--seed", "1000", "--rate", "0.5", "--duration-s", "6", "--target", "false-alarm"]
    args += ["--policy", "gated:TE", "--holdout", "2", "--json"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    gate = load_calibration(weights).gate
    assert gate is not None and gate.method == "conformal" and gate.target == "false-alarm"
    assert gate.policy == "gated:TE" and gate.seeds == (1000, 1001)
    assert out["gate"]["thresholds"] == gate.thresholds and "TE" in gate.thresholds
    assert gate.holdout["seeds"] == [1002, 1003] and gate.samples["TE"] >= 1
    assert "ADE > 2 m" in gate.failure
    spec = RunSpec("sumo_cross", None, "grip", str(weights), str(weights), 1, {"duration_s": 6.0})
    # the calibration used the thresholds of before: rebuild them from its own rollouts
    shutil.copy(SHIPPED / "calibration.json", weights / "calibration.json")
    roll = Rollouts(policy="gated:TE", labels=True)
    held = [collect_episode(spec, s, roll) for s in (1002, 1003)]
    mine = holdout_rates(held, gate.thresholds)
    for name, rates in gate.holdout["rates"].items():
        for key, value in rates.items():
            want = mine[name][key]
            assert value == want or (value is None and math.isnan(want)), (name, key)
