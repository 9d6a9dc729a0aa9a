"""K-means of sampled trajectories into the predictor's modes: batched torch, or scikit-learn.

PGP turns its hundreds of sampled trajectories into ``Z`` modes by K-means: the cluster
centres are the mode trajectories and the cluster shares their probabilities. Two
implementations of the same algorithm (Lloyd's iterations from k-means++ seeds, several
seeded restarts, the lowest inertia kept):

- :func:`kmeans_torch` clusters every group (agent x member) in one batched pass of torch
  ops; it is the predictor's default, because the closed loop clusters 50 agents x 5 members
  per step and scikit-learn's per-call cost (about 1-3 ms per ``KMeans.fit``) alone would
  exceed the step budget.
- :func:`kmeans_sklearn` calls :class:`sklearn.cluster.KMeans` per group (the reference; the
  tests check that both give the same clusters on separable data).

Both are deterministic for a given seed. Modes are ordered by share (largest first; ties keep
the clustering's order), so identical inputs give identical outputs.
"""

from __future__ import annotations

import numpy as np
import torch

from predictors.base import PredictorError


def _kmeanspp(xt: torch.Tensor, k: int, gen: torch.Generator) -> torch.Tensor:
    """k-means++ seeds ``(G, k, D)`` of the points ``xt (G, D, S)``: the first uniformly, each
    next one with probability proportional to the squared distance to the nearest seed.

    The distances to each new seed are the summed squared differences (exact, no
    cancellation, 3 ops over ``(G, D, S)``), and all the uniforms are drawn at once. When
    every point lies on a seed (a set of fewer distinct points than ``k``) the next seed is
    the last point: a copy of a seed wherever it is picked, so the clustering does not
    depend on which."""
    g, d, s = xt.shape
    pick = torch.randint(0, s, (g, 1, 1), generator=gen).expand(g, d, 1)
    us = torch.rand(max(k - 1, 0), g, 1, generator=gen, dtype=xt.dtype).unbind(0)
    c = torch.gather(xt, 2, pick)  # (G, D, 1)
    centres = [c]
    d2 = (xt - c).square_().sum(1)  # (G, S)
    for i in range(1, k):
        cdf = d2.cumsum(-1)
        idx = torch.searchsorted(cdf, cdf[:, -1:] * us[i - 1], right=True).clamp_(max=s - 1)
        c = torch.gather(xt, 2, idx.unsqueeze(1).expand(g, d, 1))
        centres.append(c)
        if i < k - 1:
            d2 = torch.minimum(d2, (xt - c).square_().sum(1))
    return torch.cat(centres, dim=2).transpose(1, 2)


def _assign(xt: torch.Tensor, centres: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The nearest centres of the points ``xt (G, D, S)``: a ``(G, k, S)`` float indicator
    (1 at every centre at the least distance: a point equally near two centres has two) and
    ``(G, 1, S)`` that least ``|c|^2 - 2 c.x``.

    The scores ``|c|^2 - 2 c.x`` of ``centres (G, k, D)`` (the squared distance less
    ``|x|^2``, which does not change the nearest centre) are one fused product. Only float ops
    over the point axis: torch's CPU kernels for ``min(dim)`` with indices, ``argmin`` and
    bool outputs are many times slower on these shapes (``(250, 10, 200)``: ``min(dim=1)``
    2.8 ms, ``amin`` 0.15 ms)."""
    cc = (centres * centres).sum(-1, keepdim=True)  # (G, k, 1)
    score = torch.baddbmm(cc, centres, xt, alpha=-2.0)
    best = score.amin(dim=1, keepdim=True)
    return torch.eq(score, best, out=score), best


def _first(near: torch.Tensor) -> torch.Tensor:
    """:func:`_assign`'s indicator with only the lowest-index nearest centre of each point
    (in place): the one-hot labels."""
    k = near.shape[1]
    rank = near.mul_(torch.arange(k, 0, -1, dtype=near.dtype).view(1, k, 1))
    return torch.eq(rank, rank.amax(dim=1, keepdim=True), out=rank)


def _sums(onehot: torch.Tensor, x1: torch.Tensor) -> torch.Tensor:
    """``(G, k, D + 1)`` per-cluster sums and counts of the points ``x1 (G, S, D + 1)`` (a
    ones column last); breaks ties in ``onehot`` first when a point counts twice (the
    counts then add up to more than the points)."""
    sc = torch.bmm(onehot, x1)
    if bool(sc[..., -1].sum() > x1.shape[0] * x1.shape[1] + 0.5):
        sc = torch.bmm(_first(onehot), x1)
    return sc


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
    g, s, d = x.shape
    if xt is None:
        xt = x.transpose(1, 2).contiguous()  # (G, D, S)
    # per-coordinate variance over the points (the contiguous last axis of xt)
    var = (xt * xt).mean(dim=-1) - xt.mean(dim=-1) ** 2
    limit = tol * var.clamp(min=0).mean(-1)
    # points with a ones column: one product gives every cluster's sum and count
    x1 = torch.cat([x, x.new_ones(g, s, 1)], dim=2)
    out = centres
    fresh = torch.ones(g, 1, 1, dtype=torch.bool)  # the sets that have not stopped yet
    # a stopped set keeps its centres (frozen in the batch: at a few updates, cheaper than
    # taking it out); the loop ends when every set has stopped
    for _ in range(max_iter):
        near, _ = _assign(xt, out)
        sc = _sums(near, x1)
        sums, counts = sc[..., :d], sc[..., d:]
        new_c = torch.where(counts > 0, sums / counts.clamp(min=1), out)
        shift = ((new_c - out) ** 2).sum(dim=(1, 2))
        out = torch.where(fresh, new_c, out)
        fresh = fresh & (shift > limit).view(g, 1, 1)
        if not bool(fresh.any()):
            break
    near, best = _assign(xt, out)
    # a point equally near two centres counts twice: break such ties (rare) to the lower
    if bool((near.sum(dim=(1, 2)) > s + 0.5).any()):
        near = _first(near)
    sse = None
    if inertia:
        xx = (xt * xt).sum(1)  # (G, S)
        sse = (best.squeeze(1) + xx).clamp(min=0).sum(-1)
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
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`kmeans_torch` with the labels as a ``(G, k, S)`` float one-hot
    (:func:`lloyd_onehot`)."""
    g, s, d = x.shape
    if s < k or k < 1:
        raise PredictorError(f"K-means needs at least k = {k} >= 1 points per set, got {s}")
    gen = torch.Generator().manual_seed(int(seed))
    xr = x.repeat(n_init, 1, 1) if n_init > 1 else x  # restart r of set i is row r * G + i
    xt = xr.transpose(1, 2).contiguous()
    seeds = _kmeanspp(xt, k, gen)
    centres, onehot, inertia = lloyd_onehot(xr, seeds, max_iter, tol, xt, inertia=n_init > 1)
    if n_init == 1:
        return centres, onehot
    best = inertia.reshape(n_init, g).argmin(0)
    pick = best * g + torch.arange(g)
    return centres[pick], onehot[pick]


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
        centres, onehot = kmeans_onehot(feats, k, n_init, max_iter, seed)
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
