"""Recordings of predictions with Z = 10 unnamed modes and sampled trajectories: the modes
are drawn as ``pred/members/mode_<z>``, the agents are tagged by mode index; the file verifies."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np

from detectors.detector import FailureDetector
from tests.fakes.modes import latent_prediction
from tests.fakes.recording import column, make_steps, read_back, record, verify


def latent_steps(n_steps: int) -> list:
    steps = []
    for step in make_steps(n_steps, n_agents=5, members=3):
        truth = step.truth
        vel = truth.speed[:, None] * np.stack([np.cos(truth.heading), np.sin(truth.heading)], -1)
        pred = latent_prediction(truth.xy, vel, truth.ids, members=3, aligned=True)
        scores = FailureDetector().score(pred)
        steps.append(dataclasses.replace(step, prediction=pred, scores=scores, thresholds={}))
    return steps


def test_ten_unnamed_modes_are_recorded_as_generic_modes(tmp_path: Path) -> None:
    path = tmp_path / "modes.rrd"
    steps = latent_steps(6)
    record(path, steps, detail="full")
    result = verify(path)
    assert result.returncode == 0, result.stderr
    data = read_back(path)
    members = sorted(e for e in data if e.startswith("/pred/members/"))
    assert members == sorted(f"/pred/members/mode_{z}" for z in range(10))
    # full detail draws every mode of every agent: K = 3 members x 5 agents per step
    strips = column(data["/pred/members/mode_7"], "LineStrips2D:strips")
    assert len(strips) == 6 and all(len(s) == 15 for s in strips)
    # the agents' labels tag the top mode by index; its probability is a component
    labels = column(data["/world/agents"], "LineStrips2D:labels")
    assert labels and all(re.fullmatch(r"10[1-4] m\d", text) for text in labels[0]), labels[0]
    assert len(column(data["/world/agents"], "Prediction:p_mode_9")[0]) == 4
    bars = column(data["/relevant/maneuver_probs"], "BarChart:values")
    assert bars and bars[0][0]["shape"] == [10]
    assert "/pred/members/straight" not in data


def permuted_per_member(pred):
    """The same hypotheses with member ``k``'s modes rolled by ``k`` places: mode ``z`` now
    means another path in every member (latent draws or clusters of separate members)."""
    k = pred.num_members
    probs = np.stack([np.roll(pred.probs[m], m, axis=-1) for m in range(k)])
    traj = np.stack([np.roll(pred.traj[m], m, axis=1) for m in range(k)])
    return dataclasses.replace(pred, probs=probs, traj=traj, aligned_modes=False)


def test_modes_not_aligned_across_members_are_drawn_by_rank(tmp_path: Path) -> None:
    steps = latent_steps(4)
    # the same hypotheses with every member's modes in another order (what Trajectron++'s
    # latent draws and PGP's per-member clusters are): recorded, not refused
    shuffled = [dataclasses.replace(s, prediction=permuted_per_member(s.prediction)) for s in steps]
    assert not shuffled[0].prediction.modes_aligned
    paths = {}
    for name, run in (("aligned", steps), ("shuffled", shuffled)):
        paths[name] = tmp_path / f"{name}.rrd"
        record(paths[name], run, detail="full")
        result = verify(paths[name])
        assert result.returncode == 0, result.stderr
    aligned, shuffled_data = read_back(paths["aligned"]), read_back(paths["shuffled"])
    # rank_1 is each member's most probable mode: its mean is the aligned top mode's mean
    mean_a = column(aligned["/pred/mean"], "LineStrips2D:strips")
    mean_s = column(shuffled_data["/pred/mean"], "LineStrips2D:strips")
    assert mean_a and len(mean_a) == len(mean_s)
    for a, s in zip(mean_a, mean_s, strict=True):
        np.testing.assert_allclose(np.array(s, float), np.array(a, float), atol=1e-4)
    # drawn as ranks, and labelled by the id alone (the top rank says nothing)
    assert "/pred/members/rank_1" in shuffled_data and "/pred/members/mode_0" not in shuffled_data
    labels = column(shuffled_data["/world/agents"], "LineStrips2D:labels")
    assert labels and all(re.fullmatch(r"10[1-4]", text) for text in labels[0]), labels[0]
    assert len(column(shuffled_data["/world/agents"], "Prediction:p_rank_1")[0]) == 4
    # the relevant agent's bars are the member mean of its sorted probabilities
    bars = column(shuffled_data["/relevant/maneuver_probs"], "BarChart:values")
    probs = np.array(bars[0][0]["buffer"], float)
    expected = np.sort(steps[0].prediction.probs[0, 0])[::-1]
    assert probs.shape == (10,) and np.all(np.diff(probs) <= 1e-7)
    np.testing.assert_allclose(np.sort(probs)[::-1], expected, atol=1e-6)
