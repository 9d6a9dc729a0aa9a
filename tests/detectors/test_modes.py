"""Scores of predictions with any number of modes Z, any horizon T and sampled trajectories."""

import math

import numpy as np
import pytest

from detectors import scores as S
from detectors.base import DetectorError
from detectors.calibration import calibrate
from detectors.detector import FailureDetector
from detectors.samples import stack_predictions
from predictors.base import Prediction
from tests.fakes.modes import latent_prediction

GAUSS = math.log(2 * math.pi) + 1.0
EPS = S.COV_FLOOR_M2


def latent(members: int = 5, aligned: bool | None = None, n: int = 4) -> Prediction:
    xy = np.arange(2 * n, dtype=float).reshape(n, 2) * 7.0
    vel = np.tile([6.0, 1.0], (n, 1))
    return latent_prediction(xy, vel, np.arange(n) + 20, members=members, aligned=aligned)


UNALIGNED = {
    "DE",
    "APE_all",
    "FPE_all",
    "APE_maxp",
    "FPE_maxp",
    "meanAPE",
    "meanFPE",
    "APE_samples",
    "FPE_samples",
}


def test_unaligned_latent_ensemble_gets_the_table_vii_scores_finite():
    pred = latent(members=5)
    pred.validate()
    det = FailureDetector()
    assert set(det.applicable(pred)) == UNALIGNED
    scores = det.score(pred)
    for name in scores:
        assert scores[name].shape == (4,) and np.isfinite(scores[name]).all(), name
    assert scores.maxima["DE"] == pytest.approx(math.log(10))
    with pytest.raises(DetectorError, match="unaligned modes"):
        det.score(pred, names=["TE"])


def test_aligned_modes_give_every_score_with_maxima_from_z():
    pred = latent(members=5, aligned=True)
    bad = np.array(pred.valid)
    bad[1] = False
    pred = Prediction(
        pred.probs,
        pred.traj,
        bad,
        pred.ids,
        mode_names=None,
        samples=pred.samples,
        aligned_modes=True,
    )
    scores = FailureDetector().score(pred)
    assert UNALIGNED | {"TE", "MI", "NMaP", "APE_z", "FPE_z", "APE_avg", "FPE_avg"} == set(scores)
    assert scores.maxima["TE"] == pytest.approx(math.log(10))
    assert scores.maxima["NMaP"] == pytest.approx(-0.1)
    for name in scores:
        assert np.isfinite(scores[name]).all(), name
        assert scores[name][1] == scores.maxima[name], name  # the invalid agent
        assert (scores[name][[0, 2, 3]] < scores.maxima[name]).all(), name


def test_uniform_ten_modes_reach_ln10():
    probs = np.full((3, 2, 10), 0.1)
    pred = Prediction(
        probs,
        np.zeros((3, 2, 10, 4, 2)),
        np.ones(2, bool),
        np.arange(2),
        mode_names=None,
        aligned_modes=True,
    )
    scores = FailureDetector(["TE", "DE", "NMaP"]).score(pred)
    np.testing.assert_allclose(scores["TE"], math.log(10))
    np.testing.assert_allclose(scores["DE"], math.log(10))
    np.testing.assert_allclose(scores["NMaP"], -0.1)


def circle(radius: np.ndarray, count: int) -> np.ndarray:
    """``(count, T, 2)`` points equally spaced on circles of ``radius (T,)`` metres."""
    angle = 2 * np.pi * np.arange(count) / count
    return radius[None, :, None] * np.stack([np.cos(angle), np.sin(angle)], -1)[:, None]


def circle_entropy(radius: float) -> float:
    # count >= 3 points equally spaced on a circle: covariance (r^2 / 2) I
    return GAUSS + math.log(radius * radius / 2 + EPS)


def test_hand_made_modes_and_samples_have_known_entropies():
    """K = 2 members, Z = 10 modes on circles, S = 8 samples on circles, T = 3."""
    t_count = 3
    mode_r = [np.array([1.0, 2.0, 3.0]), np.array([2.0, 4.0, 6.0])]  # per member, per time
    sample_r = [np.array([0.5, 1.0, 1.5]), np.array([1.0, 1.0, 1.0])]
    traj = np.stack([circle(r, 10) for r in mode_r])[:, None]  # (K, 1, Z, T, 2)
    samples = np.stack([circle(r, 8) for r in sample_r])[:, None]  # (K, 1, S, T, 2)
    probs = np.zeros((2, 1, 10))
    probs[0, 0, 3] = probs[1, 0, 7] = 1.0  # member 0's top mode is 3, member 1's is 7
    pred = Prediction(
        probs, traj, np.ones(1, bool), np.array([5]), mode_names=None, samples=samples
    )
    assert pred.horizon == t_count and pred.num_modes == 10
    s = FailureDetector().score(pred)

    member_h = np.array([[circle_entropy(r) for r in rs] for rs in mode_r])  # (K, T)
    assert s["meanAPE"][0] == pytest.approx(member_h.mean(), abs=1e-12)
    assert s["meanFPE"][0] == pytest.approx(member_h[:, -1].mean(), abs=1e-12)
    sample_h = np.array([[circle_entropy(r) for r in rs] for rs in sample_r])
    assert s["APE_samples"][0] == pytest.approx(sample_h.mean(), abs=1e-12)
    assert s["FPE_samples"][0] == pytest.approx(sample_h[:, -1].mean(), abs=1e-12)
    # all 20 trajectories: both circles, centred at 0, covariance (r0^2 + r1^2) / 4 I
    all_h = [GAUSS + math.log((a * a + b * b) / 4 + EPS) for a, b in zip(*mode_r, strict=True)]
    assert s["APE_all"][0] == pytest.approx(np.mean(all_h), abs=1e-12)
    assert s["FPE_all"][0] == pytest.approx(all_h[-1], abs=1e-12)
    # maxp: member 0's mode 3 and member 1's mode 7 (two points)
    pts = np.stack([traj[0, 0, 3], traj[1, 0, 7]])  # (2, T, 2)
    maxp_h = []
    for t in range(t_count):
        c = pts[:, t] - pts[:, t].mean(0)
        cov = c.T @ c / 2 + EPS * np.eye(2)
        maxp_h.append(GAUSS + 0.5 * math.log(np.linalg.det(cov)))
    assert s["APE_maxp"][0] == pytest.approx(np.mean(maxp_h), abs=1e-9)
    assert s["DE"][0] == pytest.approx(0.0)


def test_true_maneuver_needs_named_maneuvers_true_mode_indexes_any_modes():
    pred = latent(members=5, aligned=True, n=3)
    pred.traj[...] += np.random.default_rng(5).normal(scale=0.5, size=pred.traj.shape)
    det = FailureDetector(["APE_z"])
    with pytest.raises(DetectorError, match="pass the true mode index as true_mode"):
        det.score(pred, np.array([0, 1, 2]))
    with pytest.raises(DetectorError, match="not both"):
        det.score(pred, np.array([0, 1, 2]), true_mode=np.array([0, 1, 2]))
    with pytest.raises(DetectorError, match="index the 10 modes"):
        det.score(pred, true_mode=np.array([0, 10, 2]))
    offline = det.score(pred, true_mode=np.array([9, -1, 0]))["APE_z"]
    online = det.score(pred)["APE_z"]
    assert offline[1] == online[1]  # -1: the most likely mode
    for agent, mode in ((0, 9), (2, 0)):
        pts = pred.traj[:, agent, mode]  # (K, T, 2): the K member positions per time
        expected = S.gaussian_entropy(pts[..., 0], pts[..., 1]).mean()
        assert offline[agent] == pytest.approx(expected, abs=1e-12)
        assert offline[agent] != online[agent]


def test_alarms_use_the_maximum_of_the_scored_z():
    """A threshold between ln 4 and ln 10: a valid agent below it does not alarm (with the
    four-maneuver maximum it would), an invalid one at ln 10 does."""
    probs = np.full((1, 3, 10), 0.1)
    probs[0, 0] = np.r_[0.5, np.full(9, 0.5 / 9)]  # TE ~ 1.79: above ln 4, below 2.0
    valid = np.array([True, False, True])
    pred = Prediction(probs, np.zeros((1, 3, 10, 6, 2)), valid, np.arange(3), mode_names=None)
    cal = calibrate({"TE": np.array([1.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0])}, 0.05)
    det = FailureDetector(["TE"], calibration=cal)
    scores = det.score(pred)
    assert math.log(4) < scores["TE"][0] < cal.thresholds["TE"]
    assert scores["TE"][1] == pytest.approx(math.log(10))
    alarm = det.alarms(scores)["TE"]
    assert alarm.tolist() == [False, True, True]  # agent 2: uniform, ln 10 > 2.0


def test_nonfinite_samples_make_the_agent_unusable():
    pred = latent(members=2, n=3)
    pred.samples[1, 2, 4, 3, 0] = np.nan
    assert pred.finite_agents().tolist() == [True, True, False]
    scores = FailureDetector().score(pred)
    for name in scores:
        assert scores[name][2] == scores.maxima[name], name
        assert np.isfinite(scores[name]).all(), name


def test_stack_keeps_modes_and_samples_and_refuses_mixtures():
    a, b = latent(members=2, n=2), latent(members=2, n=3)
    both = stack_predictions([a, b])
    assert both.mode_names is None and both.num_agents == 5
    np.testing.assert_array_equal(both.samples[:, 2:], b.samples)
    named = Prediction(a.probs[:, :, :4], a.traj[:, :, :4], a.valid, a.ids)
    with pytest.raises(DetectorError, match="different mode counts"):
        stack_predictions([a, named])
    no_samples = Prediction(a.probs, a.traj, a.valid, a.ids, mode_names=None)
    with pytest.raises(DetectorError, match="different sample counts"):
        stack_predictions([a, no_samples])
