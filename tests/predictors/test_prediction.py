"""The one definition of each derived quantity of a Prediction: finiteness, member means."""

import numpy as np
import pytest

from predictors.base import MANEUVERS, Prediction, PredictorError
from tests.fakes.modes import latent_prediction


def named(k: int = 3, n: int = 4, seed: int = 0) -> Prediction:
    rng = np.random.default_rng(seed)
    probs = rng.dirichlet(np.ones(4), size=(k, n)).astype(np.float32)
    traj = rng.normal(size=(k, n, 4, 6, 2)).astype(np.float32)
    return Prediction(probs, traj, np.ones(n, bool), np.arange(n))


def test_finite_agents_cover_every_array_and_valid_is_separate():
    pred = named()
    assert pred.finite_agents().tolist() == [True] * 4 and pred.all_finite()
    pred.traj[2, 1, 3, 5, 0] = np.inf
    pred.probs[0, 3, 1] = np.nan
    assert pred.finite_agents().tolist() == [True, False, True, False]
    assert not pred.all_finite()
    invalid = Prediction(pred.probs, pred.traj, np.array([False, True, True, True]), pred.ids)
    assert invalid.usable_agents().tolist() == [False, False, True, False]
    alpha = np.ones((3, 4, 4))
    alpha[1, 2, 0] = np.nan
    with_alpha = Prediction(pred.probs, pred.traj, pred.valid, pred.ids, alpha=alpha)
    assert with_alpha.finite_agents().tolist() == [True, False, False, False]


def test_finite_agents_exact_when_the_total_overflows():
    pred = named(n=3)
    pred.traj[:, 0] = 3e38  # finite float32 values whose sum overflows
    assert pred.finite_agents().tolist() == [True, True, True]


def test_member_means_are_the_plain_numpy_operations():
    pred = named(k=5, n=7)
    np.testing.assert_array_equal(pred.mean_probs(), pred.probs.mean(axis=0))
    top = np.argmax(pred.probs.mean(axis=0), axis=-1)
    np.testing.assert_array_equal(pred.top_mode(), top)
    np.testing.assert_array_equal(pred.mean_traj(), pred.traj.mean(axis=0))
    np.testing.assert_array_equal(pred.top_traj(), pred.traj.mean(axis=0)[np.arange(7), top])
    assert pred.has_maneuvers and pred.modes_aligned and pred.mode_names == MANEUVERS


def test_unaligned_modes_refuse_member_means_but_single_members_have_them():
    xy, vel = np.zeros((2, 2)), np.tile([5.0, 0.0], (2, 1))
    pred = latent_prediction(xy, vel, np.arange(2), members=3)
    assert not pred.modes_aligned and not pred.has_maneuvers
    with pytest.raises(PredictorError, match="not aligned across members"):
        pred.top_mode()
    with pytest.raises(PredictorError, match="not aligned across members"):
        pred.mean_traj()
    one = pred.member(1)
    assert one.modes_aligned
    np.testing.assert_array_equal(one.top_traj(), one.traj[0, np.arange(2), one.top_mode()])
    aligned = latent_prediction(xy, vel, np.arange(2), members=3, aligned=True)
    assert aligned.select(np.array([1])).modes_aligned
    assert aligned.top_mode().shape == (2,)


def test_rank_aligned_sorts_each_members_modes_by_its_own_probability():
    rng = np.random.default_rng(3)
    k, n, z = 4, 3, 10
    probs = rng.dirichlet(np.ones(z), size=(k, n)).astype(np.float32)
    traj = rng.normal(size=(k, n, z, 6, 2)).astype(np.float32)
    samples = rng.normal(size=(k, n, 7, 6, 2)).astype(np.float32)
    pred = Prediction(probs, traj, np.ones(n, bool), np.arange(n), mode_names=None, samples=samples)
    ranked = pred.rank_aligned()
    assert ranked.modes_aligned and ranked.mode_names == tuple(f"rank_{r}" for r in range(1, 11))
    assert np.all(np.diff(ranked.probs, axis=-1) <= 0)  # descending in every member
    for kk in range(k):
        for a in range(n):
            order = np.argsort(-probs[kk, a])
            np.testing.assert_array_equal(ranked.probs[kk, a], probs[kk, a, order])
            np.testing.assert_array_equal(ranked.traj[kk, a], traj[kk, a, order])
    # the top mode's mean is the mean of each member's own most probable mode
    own_top = traj[np.arange(k)[:, None], np.arange(n)[None, :], probs.argmax(axis=-1)]
    assert ranked.top_mode().tolist() == [0] * n
    np.testing.assert_allclose(ranked.top_traj(), own_top.mean(axis=0), rtol=1e-6)
    assert ranked.samples is samples and ranked.ids is pred.ids  # agents untouched


def test_rank_aligned_leaves_aligned_predictions_as_they_are():
    pred = named()
    assert pred.rank_aligned() is pred
