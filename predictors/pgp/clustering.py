"""K-means of sampled trajectories into the predictor's modes: batched torch, or scikit-learn.

PGP turns its hundreds of sampled trajectories into ``Z`` modes by K-means: the cluster
centres are the mode trajectories and the cluster shares their probabilities. Two
implementations of the same algorithm (Lloyd's iterations from k-means++ seeds, several
seeded restarts, the lowest inertia kept):

- :func:`kmeans_torch` clusters every group (agent x member) in one batched pass of torch
  ops; it is the predictor's default, because the closed loop clusters 50 agents x 5 members
  per step and scikit-learn's per-call cost (about 1-3 ms per ``KMeans.fit``) alone would
  exceed the step budget. The restarts of a group run side by side as extra centre rows
  (``(G, R, k, .)``: one product per group scores every run's centres against its points),
  and may be pruned to each group's best run after a few updates (``prune_after``; the
  predictor's default keeps the best of 3 after the first update).
- :func:`kmeans_sklearn` calls :class:`sklearn.cluster.KMeans` per group (the reference; the
  tests check that both give the same clusters on separable data).

Both are deterministic for a given seed. Modes are ordered by share (largest first; ties keep
the clustering's order), so identical inputs give identical outputs.
"""

from __future__ import annotations

import numpy as np
import torch

from predictors.base import PredictorError


def _augment(xt: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The points ``xt (G, D, S)`` with a ones row, ``(G, D + 1, S)``, and their squared norms
    ``(G, 1, S)``: a centre ``c`` as the row ``[-2 c, |c|^2]`` then scores every point by one
    product, ``|c|^2 - 2 c.x`` (the squared distance less ``|x|^2``)."""
    g, d, s = xt.shape
    xa = torch.cat([xt, xt.new_ones(g, 1, s)], dim=1)
    return xa, (xt * xt).sum(1, keepdim=True)


def _rows(centres: torch.Tensor) -> torch.Tensor:
    """``(G, k, D + 1)`` rows ``[-2 c, |c|^2]`` of ``centres (G, k, D)`` (see :func:`_augment`)."""
    return torch.cat([centres * -2.0, (centres * centres).sum(-1, keepdim=True)], dim=-1)


def _kmeanspp(
    xt: torch.Tensor,
    k: int,
    runs: int,
    gen: torch.Generator,
    xa: torch.Tensor,
    xx: torch.Tensor,
) -> torch.Tensor:
    """k-means++ seeds ``(G, R, k, D)`` of ``R = runs`` independent runs on each set of the
    points ``xt (G, D, S)``: the first uniformly, each next one with probability
    proportional to the squared distance to the run's nearest seed.

    The squared distances to the runs' new seeds are one product per set of their rows
    ``[-2 c, |c|^2]`` (read from every point's row, built once) with the augmented points
    ``xa`` plus their squared norms ``xx`` (:func:`_augment`), clamped at 0: the caller
    centres the points, so the cancellation is about 1e-6 of the set's squared spread. All
    the uniforms are drawn at once and the seeds gathered at the end. When every point lies
    on a seed (a set of fewer distinct points than ``k``) the next seed is a point at the
    largest rounding residue or the last point: a copy of a seed wherever it is picked, so
    the clustering does not depend on which."""
    g, d, s = xt.shape
    first = torch.randint(0, s, (g, runs), generator=gen)
    us = torch.rand(max(k - 1, 0), g * runs, 1, generator=gen, dtype=xt.dtype).unbind(0)
    # every point's row [-2 x, |x|^2], (G, S, D + 1): a seed's row is one gather
    table = torch.cat([xt * -2.0, xx], dim=1).transpose(1, 2).contiguous()
    picks = [first]

    def dist(idx: torch.Tensor) -> torch.Tensor:  # (G, R, S) squared distances to the seeds
        row = torch.gather(table, 1, idx.unsqueeze(-1).expand(g, runs, d + 1))
        return torch.baddbmm(xx, row, xa).clamp_(min=0.0)

    d2 = dist(first)
    for i in range(1, k):
        cdf = d2.view(g * runs, s).cumsum(-1)
        idx = torch.searchsorted(cdf, cdf[:, -1:] * us[i - 1], right=True).clamp_(max=s - 1)
        picks.append(idx.view(g, runs))
        if i < k - 1:
            d2 = torch.minimum(d2, dist(picks[-1]))
    idx = torch.stack(picks, dim=2).view(g, 1, runs * k)  # (G, 1, R k)
    seeds = torch.gather(xt, 2, idx.expand(g, d, runs * k))  # (G, D, R k)
    return seeds.transpose(1, 2).reshape(g, runs, k, d)


def _assign(
    xa: torch.Tensor, centres: torch.Tensor, buf: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """The nearest centres of the augmented points ``xa (G, D + 1, S)`` (:func:`_augment`)
    among each of ``R`` runs' ``centres (G, R, k, D)``: a ``(G, R, k, S)`` float indicator
    (1 at every centre at the least distance: a point equally near two centres has two)
    and ``(G, R, 1, S)`` that least ``|c|^2 - 2 c.x``.

    The scores ``|c|^2 - 2 c.x`` (the squared distance less ``|x|^2``, which does not change
    the nearest centre) of all runs' centres are one product per set of their rows
    ``[-2 c, |c|^2]`` with ``xa`` (the runs of a set share its points: ``R`` times fewer,
    larger products than one per run). Only float ops over the point axis: torch's CPU
    kernels for ``min(dim)`` with indices, ``argmin`` and bool outputs are many times slower
    on these shapes (``(250, 10, 200)``: ``min(dim=1)`` 2.8 ms, ``amin`` 0.15 ms).
    ``buf``: a ``(G, R k, S)`` tensor to write the indicator into (a fresh tensor of these
    sizes costs its page faults again at every call)."""
    g, r, k, d = centres.shape
    score = torch.bmm(_rows(centres.reshape(g, r * k, d)), xa, out=buf).view(g, r, k, -1)
    best = score.amin(dim=2, keepdim=True)
    return torch.eq(score, best, out=score), best


def _first(near: torch.Tensor) -> torch.Tensor:
    """:func:`_assign`'s indicator ``(..., k, S)`` with only the lowest-index nearest centre
    of each point (in place): the one-hot labels."""
    k = near.shape[-2]
    rank = near.mul_(torch.arange(k, 0, -1, dtype=near.dtype).view(k, 1))
    return torch.eq(rank, rank.amax(dim=-2, keepdim=True), out=rank)


def _sums(onehot: torch.Tensor, x1: torch.Tensor) -> torch.Tensor:
    """``(G, R, k, D + 1)`` per-cluster sums and counts of the points ``x1 (G, S, D + 1)``
    (a ones column last) under ``onehot (G, R, k, S)``; breaks ties in ``onehot`` first
    when a point counts twice (the counts then add up to more than the points)."""
    g, r, k, s = onehot.shape
    sc = torch.bmm(onehot.view(g, r * k, s), x1)
    if bool(sc[..., -1].sum() > g * r * s + 0.5):
        sc = torch.bmm(_first(onehot).view(g, r * k, s), x1)
    return sc.view(g, r, k, -1)


def lloyd(
    x: torch.Tensor,
    centres: torch.Tensor,
    max_iter: int = 30,
    tol: float = 1e-4,
    xt: torch.Tensor | None = None,
    inertia: bool = True,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
    """Lloyd's iterations of ``G`` independent sets from the given centres.

    Each set stops on its own (scikit-learn's rule per fit): when its centres moved
    (squared, summed) by at most ``tol`` times its mean per-coordinate variance, which
    includes the update after which no label changed (it moves nothing); a stopped set's
    centres stay as they were then. A point equally near two
    centres goes to the lower index; an empty cluster keeps its centre (its share is 0).

    Args:
        x: ``(G, S, D)`` float points.
        centres: ``(G, k, D)`` starting centres.
        max_iter: most centre updates per set.
        tol: the relative shift tolerance.
        xt: ``x.transpose(1, 2).contiguous()`` when the caller has it.
        inertia: compute the inertia (else None is returned in its place).

    Returns:
        ``centres (G, k, D)``, ``labels (G, S)`` int64 (the nearest final centre) and the
        inertia ``(G,)`` (sum of squared distances to it).
    """
    k = centres.shape[1]
    out, onehot, sse = lloyd_onehot(x, centres, max_iter, tol, xt, inertia)
    labels = (onehot * torch.arange(k, dtype=x.dtype).view(1, k, 1)).sum(1).round()
    return out, labels.to(torch.int64), sse


def lloyd_onehot(
    x: torch.Tensor,
    centres: torch.Tensor,
    max_iter: int = 30,
    tol: float = 1e-4,
    xt: torch.Tensor | None = None,
    inertia: bool = True,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
    """:func:`lloyd` with the final labels as a ``(G, k, S)`` float one-hot (1 at each
    point's nearest final centre, the lower index on ties) in place of the labels: what
    the cluster sums and shares are products of, without an integer round trip."""
    if xt is None:
        xt = x.transpose(1, 2).contiguous()  # (G, D, S)
    out, near, sse = _lloyd_runs(x, xt, _augment(xt), centres.unsqueeze(1), max_iter, tol)
    return out.squeeze(1), near.squeeze(1), sse.squeeze(1) if inertia else None


def _lloyd_runs(
    x: torch.Tensor,
    xt: torch.Tensor,
    aug: tuple[torch.Tensor, torch.Tensor],
    centres: torch.Tensor,
    max_iter: int,
    tol: float,
    prune_after: int | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`lloyd_onehot` of ``R`` runs per set from ``centres (G, R, k, D)`` (each run
    stops on its own): centres ``(G, R', k, D)``, one-hot ``(G, R', k, S)`` and inertia
    ``(G, R')``; ``aug = _augment(xt)``.

    ``prune_after``: after this many updates (fewer than ``max_iter``) keep only each set's
    run of the least k-means objective after that update (the squared distances of the
    points to the means of the clusters the update formed; the first on a tie) and iterate
    that one alone (``R' = 1``); ``0``: the run of the least inertia to its starting
    centres; ``None``: every run to the end (``R' = R``). The objective after an update is
    known from its cluster sums (``sum |x|^2 - sum_c |sum_c|^2 / n_c``, the first term the
    set's), so pruning needs no distances of the ``R`` runs' updated centres: with
    ``prune_after = 1`` only the first assignment is ``R`` runs wide (it was two until
    12-17, when the runs were ranked by the inertia to their updated centres)."""
    g, s, d = x.shape
    r, k = centres.shape[1:3]
    xa, xx = aug
    # per-coordinate variance over the points (the contiguous last axis of xt)
    var = (xt * xt).mean(dim=-1) - xt.mean(dim=-1) ** 2
    limit = (tol * var.clamp(min=0).mean(-1)).view(g, 1)
    # points with a ones column: one product gives every cluster's sum and count
    x1 = torch.cat([x, x.new_ones(g, s, 1)], dim=2)
    out = centres
    buf = x.new_empty(g, r * k, s)
    fresh = torch.ones(g, r, 1, 1, dtype=torch.bool)  # the runs that have not stopped yet
    sets = torch.arange(g)
    near: torch.Tensor | None = None
    if prune_after == 0 and r > 1:
        near, best = _assign(xa, out, buf)
        keep = (best + xx.unsqueeze(1)).clamp(min=0).sum((2, 3)).argmin(1)  # (G,)
        out = out[sets, keep].unsqueeze(1)
        # the kept run's one-hot, copied to the front of buf (a (G, k, S) view of it)
        picked = near[sets, keep]
        buf = buf.view(-1)[: g * k * s].view(g, k, s)
        near = buf.copy_(picked).view(g, 1, k, s)
        fresh, r = fresh[:, :1], 1
    # a stopped run keeps its centres (frozen in the batch: at a few updates, cheaper than
    # taking it out); the loop ends when every run has stopped
    for it in range(max_iter):
        if near is None:
            near, _ = _assign(xa, out, buf)
        sc = _sums(near, x1)
        near = None
        sums, counts = sc[..., :d], sc[..., d:]
        new_c = torch.where(counts > 0, sums / counts.clamp(min=1), out)
        shift = ((new_c - out) ** 2).sum(dim=(2, 3))
        out = torch.where(fresh, new_c, out)
        fresh = fresh & (shift > limit).view(g, r, 1, 1)
        if it + 1 == prune_after and it + 1 < max_iter and r > 1:
            # least objective = most sum_c |sum_c|^2 / n_c (sum |x|^2 is the set's, common)
            gain = (sums * sums).sum(-1, keepdim=True).div_(counts.clamp(min=1)).sum((2, 3))
            keep = gain.argmax(1)  # (G,), the first on a tie
            out, fresh = out[sets, keep].unsqueeze(1), fresh[sets, keep].unsqueeze(1)
            buf, r = buf.view(-1)[: g * k * s].view(g, k, s), 1
        if not bool(fresh.any()):
            break
    near, best = _assign(xa, out, buf)
    # a point equally near two centres counts twice: break such ties (rare) to the lower
    if bool(near.sum() > g * r * s + 0.5):
        near = _first(near)
    sse = (best + xx.unsqueeze(1)).clamp(min=0).sum((2, 3))
    return out, near, sse


def kmeans_torch(
    x: torch.Tensor,
    k: int,
    n_init: int = 3,
    max_iter: int = 30,
    seed: int = 0,
    tol: float = 1e-4,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Batched K-means of ``G`` independent point sets.

    Args:
        x: ``(G, S, D)`` float points, ``S >= k``.
        k: clusters per set.
        n_init: seeded restarts; the lowest-inertia one is kept per set.
        max_iter: most Lloyd iterations.
        seed: seed of the k-means++ draws.
        tol: each set stops when its centres moved (squared, summed) by at most ``tol``
            times its mean per-coordinate variance (scikit-learn's rule; :func:`lloyd`).

    Returns:
        ``centres (G, k, D)`` and ``labels (G, S)``.

    Raises:
        PredictorError: fewer points than clusters.
    """
    centres, onehot = kmeans_onehot(x, k, n_init, max_iter, seed, tol)
    labels = (onehot * torch.arange(k, dtype=x.dtype).view(1, k, 1)).sum(1).round()
    return centres, labels.to(torch.int64)


def kmeans_onehot(
    x: torch.Tensor,
    k: int,
    n_init: int = 3,
    max_iter: int = 30,
    seed: int = 0,
    tol: float = 1e-4,
    prune_after: int | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`kmeans_torch` with the labels as a ``(G, k, S)`` float one-hot
    (:func:`lloyd_onehot`). The ``n_init`` runs of a set are seeded and iterated side by
    side (each its own k-means++ seeds from the one generator, each stopping on its own);
    the run of the least inertia is kept (the first on a tie). ``prune_after``: keep only
    the best run after this many updates and iterate it alone (:func:`_lloyd_runs`)."""
    g, s, d = x.shape
    if s < k or k < 1:
        raise PredictorError(f"K-means needs at least k = {k} >= 1 points per set, got {s}")
    if n_init < 1:
        raise PredictorError(f"K-means needs n_init >= 1 restarts, got {n_init}")
    gen = torch.Generator().manual_seed(int(seed))
    xt = x.transpose(1, 2).contiguous()
    aug = _augment(xt)
    seeds = _kmeanspp(xt, k, n_init, gen, *aug)  # (G, R, k, D)
    centres, onehot, inertia = _lloyd_runs(x, xt, aug, seeds, max_iter, tol, prune_after)
    if centres.shape[1] == 1:
        return centres[:, 0], onehot[:, 0]
    best = inertia.argmin(1)  # (G,)
    rows = torch.arange(g)
    return centres[rows, best], onehot[rows, best]


def kmeans_sklearn(
    x: np.ndarray, k: int, n_init: int = 3, max_iter: int = 30, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`kmeans_torch` with :class:`sklearn.cluster.KMeans` per set (numpy in and out)."""
    from sklearn.cluster import KMeans

    g, s, d = x.shape
    if s < k or k < 1:
        raise PredictorError(f"K-means needs at least k = {k} >= 1 points per set, got {s}")
    centres = np.zeros((g, k, d), dtype=np.float64)
    labels = np.zeros((g, s), dtype=np.int64)
    for i in range(g):
        km = KMeans(n_clusters=k, n_init=n_init, max_iter=max_iter, random_state=seed)
        labels[i] = km.fit_predict(np.asarray(x[i], dtype=np.float64))
        centres[i] = km.cluster_centers_
    return centres, labels


def cluster_trajectories(
    samples: torch.Tensor,
    k: int,
    method: str = "torch",
    n_init: int = 3,
    max_iter: int = 30,
    seed: int = 0,
    frames: tuple[int, ...] | None = None,
    origin: torch.Tensor | None = None,
    prune_after: int | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Modes of sampled trajectories.

    Args:
        samples: ``(G, S, T, 2)`` trajectories (metres), ``G`` independent sets.
        k: modes per set.
        method: ``"torch"`` (:func:`kmeans_torch`) or ``"sklearn"`` (:func:`kmeans_sklearn`).
        n_init, max_iter, seed: as in :func:`kmeans_torch`.
        frames: cluster on the positions at these frames only (``None``: all ``T``); the
            modes are then the means of each cluster's full trajectories.
        origin: ``(G, 1, 1, 2)`` a point of each set (metres) the K-means works relative
            to (better conditioned sums; the partition is the same); ``None``: the origin.
        prune_after: torch only: keep each set's best restart after this many updates and
            iterate it alone (:func:`kmeans_onehot`); ``None``: every restart to the end
            (scikit-learn's ``n_init``).

    Returns:
        ``traj (G, k, T, 2)`` the cluster means and ``probs (G, k)`` the cluster shares,
        ordered by share (largest first).

    Raises:
        PredictorError: an unknown method, a frame outside ``0 .. T - 1``, fewer than ``k``
            samples per set.
    """
    g, s, t, _ = samples.shape
    flat = samples.reshape(g, s, t * 2)
    if frames is None:
        feats = flat if origin is None else (samples - origin).reshape(g, s, t * 2)
    else:
        if not frames or min(frames) < 0 or max(frames) >= t:
            raise PredictorError(f"clustering frames {frames} must lie in 0..{t - 1}")
        # index_select: a list index on this axis costs about 10x more (aten::index)
        feats = samples.index_select(2, torch.tensor(frames))
        feats = (feats if origin is None else feats - origin).reshape(g, s, 2 * len(frames))
    if method == "torch":
        centres, onehot = kmeans_onehot(feats, k, n_init, max_iter, seed, prune_after=prune_after)
    elif method == "sklearn":
        c, lab = kmeans_sklearn(feats.double().numpy(), k, n_init, max_iter, seed)
        centres = torch.from_numpy(c).to(flat.dtype)
        onehot = torch.zeros(g, k, s, dtype=flat.dtype)
        onehot.scatter_(1, torch.from_numpy(lab).unsqueeze(1), 1.0)
    else:
        raise PredictorError(f"unknown clustering {method!r}; use torch or sklearn")
    counts = onehot.sum(-1).to(samples.dtype)  # (G, k)
    if frames is not None:
        # the modes over the whole horizon: each cluster's mean full trajectory
        sums = torch.bmm(onehot.to(flat.dtype), flat)
        # an empty cluster (share 0; only with repeated points) gets the set's mean
        centres = torch.where(
            counts.unsqueeze(-1) > 0,
            sums / counts.clamp(min=1).unsqueeze(-1),
            flat.mean(1, keepdim=True),
        )
    elif origin is not None:
        centres = (centres.view(g, k, t, 2) + origin).view(g, k, t * 2)
    probs = counts / s
    order = torch.argsort(probs, dim=1, descending=True, stable=True)
    centres = torch.gather(centres, 1, order[..., None].expand(-1, -1, t * 2))
    probs = torch.gather(probs, 1, order)
    return centres.reshape(g, k, t, 2), probs
