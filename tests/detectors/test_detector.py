"""FailureDetector: every applicable score, fail safe, alarms."""

import numpy as np
import pytest

from detectors.base import DetectorError
from detectors.calibration import calibrate
from detectors.detector import FailureDetector
from detectors.scores import REGISTRY
from predictors.base import TF, Prediction, Z


def random_pred(rng, k=5, n=8, alpha=False):
    probs = rng.dirichlet(np.ones(Z), size=(k, n))
    a = None
    if alpha:
        a = rng.uniform(1, 10, size=(k, n, Z))
        probs = a / a.sum(-1, keepdims=True)
    traj = rng.normal(size=(k, n, Z, TF, 2))
    return Prediction(probs, traj, np.ones(n, bool), np.arange(n) + 100, alpha=a)


def test_scores_every_applicable_score():
    rng = np.random.default_rng(0)
    ens = FailureDetector().score(random_pred(rng))
    expected = {"TE", "DE", "MI", "NMaP", "APE_z", "FPE_z", "APE_avg", "APE_maxp", "meanAPE"}
    assert expected <= set(ens)
    assert "u" not in ens and "TE_edl" not in ens
    np.testing.assert_array_equal(ens.ids, np.arange(8) + 100)
    edl = FailureDetector().score(random_pred(rng, k=1, alpha=True))
    assert {"TE_edl", "DE_edl", "MI_edl", "NMaP_edl", "u", "TE", "DE"} <= set(edl)
    assert "MI" not in edl and "APE_z" not in edl


def test_invalid_and_nonfinite_agents_get_max_never_nan():
    rng = np.random.default_rng(1)
    pred = random_pred(rng, alpha=True)
    pred.traj[1, 3] = np.nan
    pred.alpha[0, 5, 2] = np.inf
    valid = pred.valid.copy()
    valid[6] = False
    pred = Prediction(pred.probs, pred.traj, valid, pred.ids, alpha=pred.alpha)
    scores = FailureDetector().score(pred)
    for name in scores:
        v = scores[name]
        assert np.isfinite(v).all()
        assert (v[[3, 5, 6]] == scores.maxima[name]).all(), name
        assert scores.maxima[name] == REGISTRY[name].maximum(Z), name


def test_unknown_score_lists_names():
    with pytest.raises(DetectorError, match=r"unknown score 'TEE'; registered scores: TE, DE"):
        FailureDetector(["TE", "TEE"])


def test_requested_score_needing_alpha_is_one_clear_error():
    rng = np.random.default_rng(2)
    with pytest.raises(DetectorError, match="'u' needs"):
        FailureDetector(["u"]).score(random_pred(rng))


def test_malformed_prediction():
    rng = np.random.default_rng(2)
    p = random_pred(rng)
    bad = Prediction(p.probs, p.traj[:, :, :3], p.valid, p.ids)
    with pytest.raises(DetectorError, match="malformed prediction"):
        FailureDetector().score(bad)


def test_alarms_at_calibrated_thresholds():
    rng = np.random.default_rng(3)
    det = FailureDetector(["TE", "APE_z"])
    cal_scores = det.score(random_pred(rng, n=2000))
    cal = calibrate(dict(cal_scores.values), rate=0.1)
    det = FailureDetector(["TE", "APE_z"], calibration=cal)
    pred = random_pred(rng, n=4000)
    pred.valid[0] = False
    alarms = det.alarms(det.score(pred))
    assert set(alarms) == {"TE", "APE_z"}
    for a in alarms.values():
        assert a.dtype == bool and a.shape == (4000,)
        assert a[0]  # invalid agent always alarms
        assert abs(a.mean() - 0.1) < 0.03


def test_alarms_need_calibration():
    rng = np.random.default_rng(4)
    det = FailureDetector()
    with pytest.raises(DetectorError, match="no calibration"):
        det.alarms(det.score(random_pred(rng)))
    cal = calibrate({"u": np.arange(10.0)})
    with pytest.raises(DetectorError, match="has no threshold for TE"):
        FailureDetector(["TE"], calibration=cal)


def test_score_names_subset_equals_the_full_set_and_checks_names():
    rng = np.random.default_rng(7)
    pred = random_pred(rng)
    full = FailureDetector().score(pred)
    part = FailureDetector().score(pred, names=("FPE_z", "TE"))
    assert part.names == ("FPE_z", "TE")
    for name in part.names:
        np.testing.assert_array_equal(part[name], full[name])
    assert FailureDetector().score(pred, names=()).names == ()
    with pytest.raises(DetectorError, match="unknown score 'XX'"):
        FailureDetector().score(pred, names=("XX",))
    with pytest.raises(DetectorError, match="needs"):
        FailureDetector().score(pred, names=("u",))  # no EDL alpha


def test_scoring_steps_side_by_side_equals_scoring_each_step():
    """The closed loop's online detection scores many steps in one call on the agent axis."""
    rng = np.random.default_rng(8)
    steps = [random_pred(rng, n=n) for n in (3, 0, 7, 1)]
    steps[2].traj[0, 4] = np.nan  # an invalid agent keeps its fail-safe maxima
    both = Prediction(
        np.concatenate([p.probs for p in steps], 1),
        np.concatenate([p.traj for p in steps], 1),
        np.concatenate([p.valid for p in steps]),
        np.concatenate([p.ids for p in steps]),
    )
    det = FailureDetector()
    batched = det.score(both)
    for name in batched.names:
        each = np.concatenate([det.score(p)[name] for p in steps])
        np.testing.assert_array_equal(batched[name], each)  # bit for bit
