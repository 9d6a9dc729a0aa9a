"""Evaluation metrics: AUROC vs sklearn, cut-off curves, AUCOC, IS, AURC, trajectory errors."""

import numpy as np
import pytest
from sklearn.metrics import roc_auc_score

from detectors import evaluation as E
from detectors.base import DetectorError


@pytest.mark.parametrize("seed", range(5))
def test_auroc_equals_sklearn_random(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 3000))
    y = rng.random(n) < rng.uniform(0.05, 0.95)
    y[0], y[1] = True, False
    s = rng.normal(size=n) + y * rng.uniform(0, 2)
    assert E.auroc(s, y) == pytest.approx(roc_auc_score(y, s), abs=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_auroc_equals_sklearn_with_ties(seed):
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(2, 3000))
    y = rng.random(n) < 0.3
    y[0], y[1] = True, False
    s = rng.integers(0, int(rng.integers(1, 6)), size=n).astype(float)  # heavy ties
    assert E.auroc(s, y) == pytest.approx(roc_auc_score(y, s), abs=1e-9)


def test_auroc_edge_cases():
    assert E.auroc(np.array([0.1, 0.2]), np.array([True, True])) != E.auroc(
        np.array([0.1, 0.2]), np.array([True, True])
    )  # NaN: one class only
    assert E.auroc(np.array([1.0, 0.0]), np.array([True, False])) == 1.0
    assert E.auroc(np.array([0.0, 1.0]), np.array([True, False])) == 0.0
    assert E.auroc(np.array([1.0, 1.0]), np.array([True, False])) == 0.5


def test_kept_means_matches_brute_force_and_handles_ties():
    rng = np.random.default_rng(0)
    metric = rng.normal(size=50)
    score = rng.normal(size=50)
    keep = np.arange(1, 51)
    brute = [metric[np.argsort(score)[:k]].mean() for k in keep]
    np.testing.assert_allclose(E.kept_means(metric, score, keep), brute)
    # a tie group straddling the cut contributes its group mean
    m = np.array([0.0, 1.0, 3.0, 10.0])
    s = np.array([0.0, 1.0, 1.0, 2.0])
    np.testing.assert_allclose(E.kept_means(m, s, np.array([1, 2, 3, 4])), [0.0, 1.0, 4 / 3, 3.5])


def test_perfect_ranking_gives_is_one_and_optimal_aucoc():
    rng = np.random.default_rng(1)
    correct = (rng.random(1000) < 0.8).astype(float)
    score = (1 - correct) + 0.01 * rng.random(1000)
    summary = E.summarize_cutoff("accuracy", correct, {"perfect": score}, higher_is_better=True)
    assert summary.aucoc["perfect"] == pytest.approx(summary.optimal)
    assert summary.improvement["perfect"] == pytest.approx(1.0)
    err = rng.gamma(2.0, size=1000)
    summary = E.summarize_cutoff("ADE", err, {"perfect": err * 3 + 1}, higher_is_better=False)
    assert summary.aucoc["perfect"] == pytest.approx(summary.optimal)
    assert summary.improvement["perfect"] == pytest.approx(1.0)
    assert summary.optimal < summary.random


def test_random_ranking_gives_is_near_zero():
    rng = np.random.default_rng(2)
    err = rng.gamma(2.0, size=20000)
    summary = E.summarize_cutoff("ADE", err, {"random": rng.random(20000)}, False)
    assert abs(summary.improvement["random"]) < 0.05
    assert summary.random == pytest.approx(err.mean())
    np.testing.assert_allclose(E.random_curve(err), err.mean())


def test_cutoff_curve_grid_and_start():
    rng = np.random.default_rng(3)
    acc = (rng.random(500) < 0.7).astype(float)
    curve = E.cutoff_curve(acc, rng.random(500))
    assert curve.shape == E.CUTOFF_GRID.shape
    assert E.CUTOFF_GRID[0] == 0.0 and E.CUTOFF_GRID[-1] < 1.0
    assert curve[0] == pytest.approx(acc.mean())  # nothing removed at r = 0
    opt = E.optimal_curve(acc, higher_is_better=True)
    assert (np.diff(opt) >= -1e-12).all() and opt[-1] == 1.0


def test_aurc():
    risk = np.array([0.0, 0.0, 1.0, 1.0])
    good = E.aurc(risk, np.array([0.0, 0.1, 0.9, 1.0]))
    bad = E.aurc(risk, np.array([1.0, 0.9, 0.1, 0.0]))
    assert good == pytest.approx((0 + 0 + 1 / 3 + 1 / 2) / 4)
    assert bad == pytest.approx((1 + 1 + 2 / 3 + 1 / 2) / 4)


def test_aucoc_is_mean_height():
    grid = np.linspace(0, 0.5, 11)
    assert E.aucoc(np.full(11, 0.3), grid) == pytest.approx(0.3)
    assert E.aucoc(grid, grid) == pytest.approx(0.25)


def test_trajectory_errors_known_answers():
    k, m, z, tf = 2, 1, 4, 3
    traj = np.zeros((k, m, z, tf, 2))
    future = np.zeros((m, tf, 2))
    traj[0, 0, 1, :, 0] = 1.0  # member 0, maneuver 1: 1 m off everywhere
    traj[1, 0, 1, :, 0] = 3.0  # member 1: 3 m off
    traj[1, 0, 1, -1, 0] = -1.0  # ... but at the end -1 m
    err = E.trajectory_errors(traj, future, np.array([1]))
    assert err["minADE_z"][0] == pytest.approx(1.0)
    assert err["meanADE_z"][0] == pytest.approx((1 + (3 + 3 + 1) / 3) / 2)
    assert err["ADE_z_avg"][0] == pytest.approx((2 + 2 + 0) / 3)
    assert err["minFDE_z"][0] == pytest.approx(1.0)
    assert err["meanFDE_z"][0] == pytest.approx(1.0)
    assert err["FDE_z_avg"][0] == pytest.approx(0.0)
    assert err["minADE"][0] == pytest.approx(0.0)  # maneuver 0 is exact
    assert set(err) == set(E.TRAJECTORY_ERRORS)
    with pytest.raises(DetectorError, match="known true maneuver"):
        E.trajectory_errors(traj, future, np.array([-1]))


def test_bad_inputs():
    with pytest.raises(DetectorError, match="non-finite"):
        E.auroc(np.array([np.nan, 1.0]), np.array([True, False]))
    with pytest.raises(DetectorError, match="differ"):
        E.cutoff_curve(np.ones(3), np.ones(4))
