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


def _sq_dist(xt: torch.Tensor, xx: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
    """``(G, k, S)`` squared distances of the points ``xt (G, D, S)`` (squared norms
    ``xx (G, 1, S)``) to the centres ``c (G, k, D)``."""
    return (xx - 2 * torch.bmm(c, xt) + (c * c).sum(-1, keepdim=True)).clamp(min=0)


def _draw(weights: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """One index per row of ``weights (G, S)`` with probability proportional to the weight
    (inverse CDF; the uniform draw comes from ``gen``)."""
    cdf = weights.cumsum(-1)
    u = torch.rand(weights.shape[0], 1, generator=gen, dtype=weights.dtype) * cdf[:, -1:]
    return torch.searchsorted(cdf, u, right=True).clamp(max=weights.shape[1] - 1).squeeze(1)


def _kmeanspp(xt: torch.Tensor, xx: torch.Tensor, k: int, gen: torch.Generator) -> torch.Tensor:
    """k-means++ seeds ``(G, k, D)`` of the points ``xt (G, D, S)``: the first uniformly, each
    next one with probability proportional to the squared distance to the nearest seed."""
    g, _, s = xt.shape
    rows = torch.arange(g)
    pts = xt.transpose(1, 2)  # (G, S, D) view
    pick = torch.randint(0, s, (g,), generator=gen)
    centres = [pts[rows, pick]]
    d2 = _sq_dist(xt, xx, centres[0][:, None])[:, 0]
    for _ in range(1, k):
        w = d2 + (d2.sum(-1, keepdim=True) <= 0).to(d2.dtype)  # all points equal: uniform
        c = pts[rows, _draw(w, gen)]
        centres.append(c)
        d2 = torch.minimum(d2, _sq_dist(xt, xx, c[:, None])[:, 0])
    return torch.stack(centres, dim=1)


def _nearest(
    xt: torch.Tensor, xx: torch.Tensor, centres: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Nearest centre ``(G, S)`` and its squared distance ``(G, S)``; ties go to the lower
    index (``torch.min`` returns the first minimum). The reduction runs over axis 1 of the
    ``(G, k, S)`` distances, contiguous along the points: much faster than over a short last
    axis."""
    best, label = torch.min(_sq_dist(xt, xx, centres), dim=1)
    return label, best


def _lloyd(
    x: torch.Tensor,
    xt: torch.Tensor,
    xx: torch.Tensor,
    centres: torch.Tensor,
    max_iter: int,
    tol: float,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    g, s, d = x.shape
    k = centres.shape[1]
    flat = x.reshape(g * s, d)
    offset = (torch.arange(g) * k)[:, None]
    # scikit-learn's stopping rule: centre shift below tol x the mean per-feature variance
    limit = tol * x.var(dim=1, unbiased=False).mean(-1)
    labels, _ = _nearest(xt, xx, centres)
    for _ in range(max_iter):
        idx = (labels + offset).reshape(-1)
        counts = torch.bincount(idx, minlength=g * k).reshape(g, k).to(x.dtype)
        sums = torch.zeros(g * k, d, dtype=x.dtype).index_add_(0, idx, flat).reshape(g, k, d)
        # an empty cluster keeps its centre (its share is then 0)
        new_c = torch.where(counts[..., None] > 0, sums / counts.clamp(min=1)[..., None], centres)
        shift = ((new_c - centres) ** 2).sum(dim=(1, 2))
        centres = new_c
        new, _ = _nearest(xt, xx, centres)
        if torch.equal(new, labels) or bool((shift <= limit).all()):
            labels = new
            break
        labels = new
    labels, d2 = _nearest(xt, xx, centres)
    return centres, labels, d2.sum(-1)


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
        tol: stop when no label changes, or when every set's centres moved (squared, summed)
            by at most ``tol`` times its mean per-coordinate variance (scikit-learn's rule).

    Returns:
        ``centres (G, k, D)`` and ``labels (G, S)``.

    Raises:
        PredictorError: fewer points than clusters.
    """
    g, s, d = x.shape
    if s < k or k < 1:
        raise PredictorError(f"K-means needs at least k = {k} >= 1 points per set, got {s}")
    gen = torch.Generator().manual_seed(int(seed))
    xr = x.repeat(n_init, 1, 1).contiguous()  # restart r of set i is row r * G + i
    xt = xr.transpose(1, 2).contiguous()
    xx = (xr * xr).sum(-1)[:, None]
    centres, labels, inertia = _lloyd(xr, xt, xx, _kmeanspp(xt, xx, k, gen), max_iter, tol)
    best = inertia.reshape(n_init, g).argmin(0)
    pick = best * g + torch.arange(g)
    return centres[pick], labels[pick]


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
) -> tuple[torch.Tensor, torch.Tensor]:
    """Modes of sampled trajectories.

    Args:
        samples: ``(G, S, T, 2)`` trajectories (metres), ``G`` independent sets.
        k: modes per set.
        method: ``"torch"`` (:func:`kmeans_torch`) or ``"sklearn"`` (:func:`kmeans_sklearn`).
        n_init, max_iter, seed: as in :func:`kmeans_torch`.

    Returns:
        ``traj (G, k, T, 2)`` the cluster means and ``probs (G, k)`` the cluster shares,
        ordered by share (largest first).
    """
    g, s, t, _ = samples.shape
    flat = samples.reshape(g, s, t * 2)
    if method == "torch":
        centres, labels = kmeans_torch(flat, k, n_init, max_iter, seed)
    elif method == "sklearn":
        c, lab = kmeans_sklearn(flat.double().numpy(), k, n_init, max_iter, seed)
        centres, labels = torch.from_numpy(c).to(flat.dtype), torch.from_numpy(lab)
    else:
        raise PredictorError(f"unknown clustering {method!r}; use torch or sklearn")
    counts = torch.nn.functional.one_hot(labels, k).sum(1).to(samples.dtype)  # (G, k)
    probs = counts / s
    order = torch.argsort(probs, dim=1, descending=True, stable=True)
    centres = torch.gather(centres, 1, order[..., None].expand(-1, -1, t * 2))
    probs = torch.gather(probs, 1, order)
    return centres.reshape(g, k, t, 2), probs
