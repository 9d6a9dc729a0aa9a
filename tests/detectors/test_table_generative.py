"""Table VII for sampling predictors (detectors.table_generative) on constructed samples."""

from __future__ import annotations

import numpy as np
import pytest

from detectors.base import DetectorError
from detectors.table_generative import ROWS, member_errors, table7, to_csv, to_markdown
from predictors.base import TF, Prediction


def test_member_errors_by_hand():
    traj = np.zeros((2, 1, 3, TF, 2))
    traj[0, 0, 1] = 1.0  # mode 1 of member 0 sits at (1, 1): distance sqrt 2
    traj[1, 0, :, :, 0] = 3.0  # member 1: every mode 3 m away
    probs = np.array([[[0.2, 0.7, 0.1]], [[1 / 3, 1 / 3, 1 / 3]]])
    err = member_errors(traj, probs, np.zeros((1, TF, 2)))
    np.testing.assert_allclose(err["minADE"], [[0.0], [3.0]])
    np.testing.assert_allclose(err["meanADE"], [[np.sqrt(2) / 3], [3.0]])
    np.testing.assert_allclose(err["maxpADE"], [[np.sqrt(2)], [3.0]])
    np.testing.assert_allclose(err["minminADE"], [0.0])
    with pytest.raises(DetectorError):
        member_errors(traj, probs[:, :, :2], np.zeros((1, TF, 2)))


def _spread_prediction(m: int = 200, k: int = 3, z: int = 10) -> tuple[Prediction, np.ndarray]:
    """Modes spread around the truth with a per-sample scale: the wider the modes, the
    larger every mean error and the larger every entropy score."""
    rng = np.random.default_rng(0)
    scale = np.linspace(0.1, 5.0, m)
    unit = rng.normal(size=(z, TF, 2))
    unit -= unit.mean(0)
    traj = scale[None, :, None, None, None] * np.broadcast_to(unit, (k, m, z, TF, 2))
    probs = np.full((k, m, z), 1.0 / z)
    probs[..., 0] += 0.01
    probs /= probs.sum(-1, keepdims=True)
    pred = Prediction(probs=probs, traj=traj.copy(), valid=np.ones(m, bool), ids=np.arange(m),
                      mode_names=None)  # fmt: skip
    return pred, np.zeros((m, TF, 2))


def test_a_score_that_orders_the_errors_perfectly_has_is_one():
    pred, fut = _spread_prediction()
    t = table7(pred, fut)
    assert list(t.rows) == [r[0] for r in ROWS]
    for label in ("(mean)minADE", "(mean)meanADE", "(mean)meanFDE", "minminADE"):
        single, ens = t.rows[label]
        assert ens.improvement == pytest.approx(1.0, abs=1e-9)
        assert ens.optimal <= ens.uncertainty + 1e-12 <= ens.random + 1e-12
        if single is not None:
            assert single.improvement == pytest.approx(1.0, abs=1e-9)
    assert t.rows["minminADE"][0] is None
    # identical members agree on their most probable mode: APE_maxp is the floor everywhere,
    # a constant score, so it ranks like chance
    assert t.rows["meanmaxpADE"][1].improvement == pytest.approx(0.0, abs=1e-9)
    assert t.quality["single_meanADE_m"] > t.quality["single_minADE_m"]
    md, csv_text = to_markdown(t, "t", {"kinematic": 1.0}), to_csv(t)
    assert "0.088/0.167/0.378/0.730" in md and "kinematic: 1.000" in md
    assert csv_text.count("\n") == 1 + 4 * 2 + 2


def test_a_shuffled_score_is_near_random():
    pred, fut = _spread_prediction(m=400)
    perm = np.random.default_rng(1).permutation(400)
    shuffled = Prediction(probs=pred.probs, traj=pred.traj[:, perm], valid=pred.valid,
                          ids=pred.ids, mode_names=None)  # fmt: skip
    t = table7(shuffled, fut)  # errors follow the truth at 0, scores follow the shuffled spread
    # the errors are the shuffled scale too: still perfectly ordered (same permutation)
    assert t.rows["(mean)meanADE"][1].improvement == pytest.approx(1.0, abs=1e-9)
    wrong = Prediction(probs=pred.probs, traj=pred.traj, valid=pred.valid, ids=pred.ids,
                       mode_names=None)  # fmt: skip
    far = fut + np.random.default_rng(2).normal(0, 3.0, (400, 1, 2))  # truth off-centre
    t2 = table7(wrong, far[perm])
    assert abs(t2.rows["(mean)minADE"][1].improvement) < 0.6


def test_refuses_a_single_member_and_invalid_samples():
    pred, fut = _spread_prediction(k=1)
    with pytest.raises(DetectorError, match="K >= 2"):
        table7(pred, fut)
    pred, fut = _spread_prediction()
    bad = Prediction(probs=pred.probs, traj=pred.traj, valid=np.r_[False, pred.valid[1:]],
                     ids=pred.ids, mode_names=None)  # fmt: skip
    with pytest.raises(DetectorError, match="valid"):
        table7(bad, fut)
