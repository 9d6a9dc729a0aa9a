"""Batched torch K-means against scikit-learn, determinism, degenerate sets."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from sklearn.metrics import adjusted_rand_score

from predictors.base import PredictorError
from predictors.pgp.clustering import cluster_trajectories, kmeans_sklearn, kmeans_torch, lloyd


def blobs(groups: int, k: int, s: int, d: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    centres = rng.normal(size=(groups, k, d)) * 10.0
    which = np.stack([rng.permutation(np.arange(s) % k) for _ in range(groups)])
    pts = np.take_along_axis(centres, which[..., None], axis=1)
    return pts + rng.normal(size=(groups, s, d)) * 0.1


def test_torch_equals_sklearn_on_separable_sets():
    x = blobs(6, 10, 200, 12, seed=1)
    c_t, l_t = kmeans_torch(torch.from_numpy(x), 10, n_init=3, seed=0)
    c_s, l_s = kmeans_sklearn(x, 10, n_init=3, seed=0)
    for i in range(6):
        assert adjusted_rand_score(l_t[i].numpy(), l_s[i]) == 1.0
        # the same centres, up to their order
        a = np.sort(c_t[i].numpy().round(6), axis=0)
        b = np.sort(c_s[i].round(6), axis=0)
        np.testing.assert_allclose(a, b, atol=1e-5)


def test_seeded_and_reproducible():
    x = torch.from_numpy(np.random.default_rng(2).normal(size=(5, 120, 12)))
    a = cluster_trajectories(x.reshape(5, 120, 6, 2), 10, seed=7)
    b = cluster_trajectories(x.reshape(5, 120, 6, 2), 10, seed=7)
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
    probs = a[1]
    torch.testing.assert_close(probs.sum(-1), torch.ones(5, dtype=probs.dtype))
    assert (probs[:, :-1] >= probs[:, 1:]).all()  # ordered by share


def test_cluster_means_and_shares_on_known_samples():
    # 30 samples at +1 m, 10 at -1 m (every coordinate), 2 clusters
    s = torch.cat([torch.ones(30, 6, 2), -torch.ones(10, 6, 2)]).unsqueeze(0).double()
    traj, probs = cluster_trajectories(s, 2)
    torch.testing.assert_close(probs[0], torch.tensor([0.75, 0.25], dtype=torch.float64))
    torch.testing.assert_close(traj[0, 0], torch.ones(6, 2, dtype=torch.float64))
    torch.testing.assert_close(traj[0, 1], -torch.ones(6, 2, dtype=torch.float64))


def test_fewer_distinct_points_than_clusters():
    s = torch.zeros(2, 50, 6, 2)
    s[:, 25:] = 1.0  # two distinct trajectories, ten clusters
    traj, probs = cluster_trajectories(s, 10)
    assert torch.isfinite(traj).all()
    torch.testing.assert_close(probs.sum(-1), torch.ones(2))
    assert (probs > 0).sum(-1).tolist() == [2, 2]


def test_too_few_points_is_an_error():
    with pytest.raises(PredictorError, match="at least k = 10"):
        kmeans_torch(torch.zeros(1, 5, 2), 10)
    with pytest.raises(PredictorError, match="unknown clustering"):
        cluster_trajectories(torch.zeros(1, 20, 6, 2), 10, method="scipy")


def lloyd_one_set(x: np.ndarray, c: np.ndarray, max_iter: int, tol: float):
    """Lloyd's iterations of one set, spelled out (scikit-learn's stopping rule)."""
    limit = tol * x.var(axis=0).mean()
    for _ in range(max_iter):
        d2 = ((x[:, None] - c[None]) ** 2).sum(-1)
        lab = d2.argmin(1)  # the first of equally near centres
        new = np.array([x[lab == j].mean(0) if (lab == j).any() else c[j] for j in range(len(c))])
        shift = ((new - c) ** 2).sum()
        c = new
        if shift <= limit:
            break
    return c, ((x[:, None] - c[None]) ** 2).sum(-1).argmin(1)


@pytest.mark.parametrize("max_iter", [2, 30])
def test_batched_lloyd_equals_the_per_set_loop(max_iter):
    # overlapping clusters, so that the sets need different numbers of iterations and
    # leave the batch at different times
    rng = np.random.default_rng(4)
    x = blobs(9, 4, 150, 12, seed=3) + rng.normal(size=(9, 150, 12)) * 6.0
    start = x[:, rng.choice(150, 10, replace=False)].copy()
    got_c, got_l, inertia = lloyd(torch.from_numpy(x), torch.from_numpy(start), max_iter)
    for i in range(9):
        c, lab = lloyd_one_set(x[i], start[i], max_iter, 1e-4)
        np.testing.assert_allclose(got_c[i].numpy(), c, atol=1e-9)
        np.testing.assert_array_equal(got_l[i].numpy(), lab)
        d2 = ((x[i] - c[lab]) ** 2).sum()
        assert inertia[i].item() == pytest.approx(d2, rel=1e-9)


def test_equally_near_points_go_to_the_lower_centre():
    x = torch.tensor([[[0.0], [1.0], [2.0], [2.0]]], dtype=torch.float64)
    # the point at 1 is equally near both centres; duplicated centres tie on every point
    for start, want in (([[0.0], [2.0]], [0, 0, 1, 1]), ([[5.0], [5.0]], [0, 0, 0, 0])):
        _, lab, _ = lloyd(x, torch.tensor([start], dtype=torch.float64), max_iter=1)
        assert lab[0].tolist() == want


def _runs(x: torch.Tensor, k: int, n_init: int, seed: int) -> torch.Tensor:
    """The k-means++ seeds ``(G, R, k, D)`` kmeans_onehot draws for ``seed``."""
    from predictors.pgp.clustering import _augment, _kmeanspp

    xt = x.transpose(1, 2).contiguous()
    return _kmeanspp(xt, k, n_init, torch.Generator().manual_seed(seed), *_augment(xt))


def _onehot_labels(onehot: torch.Tensor) -> torch.Tensor:
    return onehot.argmax(-2)  # (..., k, S) -> (..., S)


def test_restarts_side_by_side_equal_each_run_alone():
    """The R runs of a set iterated side by side: the kept one is the run of the least
    inertia among the same seeds each iterated alone by lloyd."""
    from predictors.pgp.clustering import kmeans_onehot

    x = torch.from_numpy(np.random.default_rng(3).normal(size=(6, 80, 4)))
    seeds = _runs(x, 5, 3, seed=11)
    alone = [lloyd(x, seeds[:, r], max_iter=4) for r in range(3)]
    sse = torch.stack([a[2] for a in alone], 1)  # (G, R)
    assert (sse.argmin(1) != 0).any()  # a restart other than the first wins somewhere
    centres, onehot = kmeans_onehot(x, 5, n_init=3, max_iter=4, seed=11)
    for i, r in enumerate(sse.argmin(1).tolist()):
        torch.testing.assert_close(centres[i], alone[r][0][i])
        assert torch.equal(_onehot_labels(onehot[i]), alone[r][1][i])


def _objective_after_update(x: torch.Tensor, seeds: torch.Tensor) -> torch.Tensor:
    """``(G,)`` k-means objective after one update from ``seeds (G, k, D)``: the squared
    distances of the points to the means of the clusters their nearest seeds form."""
    lab = torch.cdist(x, seeds).argmin(-1)  # (G, S)
    out = []
    for g in range(x.shape[0]):
        tot = x.new_zeros(())
        for c in lab[g].unique():
            pts = x[g, lab[g] == c]
            tot = tot + ((pts - pts.mean(0)) ** 2).sum()
        out.append(tot)
    return torch.stack(out)


def test_pruned_restarts_continue_the_best_run_after_the_first_update():
    """prune_after = 1: every run updated once, each set's run of the least objective after
    that update (points to the means of the clusters it formed) kept and iterated alone
    (tol 0: a run stops only at a fixed point, so splitting the iterations changes
    nothing)."""
    from predictors.pgp.clustering import kmeans_onehot

    x = torch.from_numpy(np.random.default_rng(4).normal(size=(8, 60, 4)))
    seeds = _runs(x, 6, 3, seed=5)
    first = [lloyd(x, seeds[:, r], max_iter=1, tol=0.0) for r in range(3)]
    obj = torch.stack([_objective_after_update(x, seeds[:, r]) for r in range(3)], 1)
    keep = obj.argmin(1)
    assert len(keep.unique()) > 1  # the kept run differs between sets here
    start = torch.stack([first[r][0][i] for i, r in enumerate(keep.tolist())])
    want_c, want_l, _ = lloyd(x, start, max_iter=2, tol=0.0)
    centres, onehot = kmeans_onehot(x, 6, n_init=3, max_iter=3, seed=5, tol=0.0, prune_after=1)
    torch.testing.assert_close(centres, want_c)
    assert torch.equal(_onehot_labels(onehot), want_l)
    full, _ = kmeans_onehot(x, 6, n_init=3, max_iter=3, seed=5, tol=0.0)
    never, _ = kmeans_onehot(x, 6, n_init=3, max_iter=3, seed=5, tol=0.0, prune_after=3)
    assert torch.equal(never, full)  # pruning after the last update is no pruning
    assert not torch.equal(centres, full)  # and pruning after the first one differs here


def test_pruned_before_any_update_keeps_the_seeds_of_least_inertia():
    """prune_after = 0: each set's run whose seeds have the least inertia is iterated
    alone from its seeds."""
    from predictors.pgp.clustering import kmeans_onehot

    x = torch.from_numpy(np.random.default_rng(6).normal(size=(8, 60, 4)))
    seeds = _runs(x, 6, 3, seed=2)
    inertia = torch.stack(
        [(torch.cdist(x, seeds[:, r]).amin(-1) ** 2).sum(-1) for r in range(3)], 1
    )
    keep = inertia.argmin(1)
    assert len(keep.unique()) > 1
    start = seeds[torch.arange(8), keep]
    want_c, want_l, _ = lloyd(x, start, max_iter=3, tol=0.0)
    centres, onehot = kmeans_onehot(x, 6, n_init=3, max_iter=3, seed=2, tol=0.0, prune_after=0)
    torch.testing.assert_close(centres, want_c)
    assert torch.equal(_onehot_labels(onehot), want_l)
