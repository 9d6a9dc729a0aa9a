"""The latent variable of the Trajectron++-style model and the terms of its ELBO.

``z`` is one of ``latent = 25`` values; the prior ``p(z|x)`` and the posterior ``q(z|x,y)``
are MLPs with one hidden layer (``latent_hidden``). Losses (:func:`elbo_terms`) follow the
original's ``train_loss``: with all 25 values of ``z`` enumerated, ``log p(y_t|x) =
logsumexp_z (log q(z|x,y) + log N(y_t; mu_zt, S_zt))`` clipped at :data:`LOG_P_MAX` per step
and summed over the steps; the KL of the categoricals ``KL(q || p)`` averaged over the batch
with a floor (free bits, ``kl_min``); and the mutual information of ``p`` over the batch
(the original's ``mutual_inf_p``, which keeps the prior from collapsing to one value).
``ELBO = LL - beta KL + MI_p``; ``beta`` is annealed in training (:func:`kl_weight`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from predictors.stacked import (
    StackedNet,  # the TrajectronNet (model.py) its functions use
    lin,
)

LOG_P_MAX = 6.0  # per-step log-likelihood clip of the original (log_p_yt_xz_max)


def prior_logits(net: StackedNet, x: torch.Tensor) -> torch.Tensor:
    """``(K, R, latent)`` logits of ``p(z|x)`` from the condition ``x (K, R, x_dim)``."""
    hid = torch.relu(lin(x, net.p("p1.w"), net.p("p1.b")))
    return lin(hid, net.p("p2.w"), net.p("p2.b"))


def posterior_logits(net: StackedNet, x: torch.Tensor, y_e: torch.Tensor) -> torch.Tensor:
    """``(K, R, latent)`` logits of ``q(z|x,y)`` from ``x`` and the future's encoding ``y_e
    (K, R, 2 future_hidden)``."""
    hid = torch.relu(lin(torch.cat((x, y_e), -1), net.p("q1.w"), net.p("q1.b")))
    return lin(hid, net.p("q2.w"), net.p("q2.b"))


def kl_weight(step: int, crossover: int, divisor: float, start: float, finish: float) -> float:
    """The original's sigmoid annealing of the KL weight: ``start`` at step 0 rising to
    ``finish``, half-way at ``crossover``, over a width ``crossover / divisor``."""
    width = max(crossover / divisor, 1e-9)
    return start + (finish - start) / (1.0 + math.exp(-(step - crossover) / width))


def gaussian_log_prob(y: torch.Tensor, mean: torch.Tensor, cov: torch.Tensor) -> torch.Tensor:
    """Log density of bivariate Gaussians: ``y, mean (..., 2)``, ``cov (..., 2, 2)`` ->
    ``(...)``."""
    a, b, c = cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1]
    det = (a * c - b * b).clamp_min(1e-12)
    d = y - mean
    quad = (c * d[..., 0] ** 2 - 2 * b * d[..., 0] * d[..., 1] + a * d[..., 1] ** 2) / det
    return -math.log(2 * math.pi) - 0.5 * torch.log(det) - 0.5 * quad


def categorical_kl(logits_q: torch.Tensor, logits_p: torch.Tensor) -> torch.Tensor:
    """``KL(q || p)`` of categoricals given by logits over the last axis (nats)."""
    lq, lp = torch.log_softmax(logits_q, -1), torch.log_softmax(logits_p, -1)
    return (lq.exp() * (lq - lp)).sum(-1)


def batch_mutual_information(logits: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """``H(mean p) - mean H(p)`` over the rows of ``logits (K, R, Z)`` weighted by
    ``weight (K, R)`` (0/1), per member ``(K,)`` (the original's ``mutual_inf_mc``)."""
    logp = torch.log_softmax(logits, -1)
    p = logp.exp()
    n = weight.sum(1).clamp_min(1.0)
    mean_p = (p * weight[..., None]).sum(1) / n[:, None]
    h_mean = -(mean_p * torch.log(mean_p.clamp_min(1e-12))).sum(-1)
    h_each = (-(p * logp).sum(-1) * weight).sum(1) / n
    return h_mean - h_each


@dataclass(frozen=True)
class ElboTerms:
    """Per-member terms ``(K,)`` of one batch (means over its valid rows)."""

    log_likelihood: torch.Tensor
    kl: torch.Tensor
    kl_floored: torch.Tensor
    mutual_info_p: torch.Tensor

    def elbo(self, beta: float) -> torch.Tensor:
        return self.log_likelihood - beta * self.kl_floored + self.mutual_info_p


def elbo_terms(
    mean: torch.Tensor,
    cov: torch.Tensor,
    fut_local: torch.Tensor,
    logits_q: torch.Tensor,
    logits_p: torch.Tensor,
    weight: torch.Tensor,
    kl_min: float,
) -> ElboTerms:
    """The ELBO's terms with every latent value decoded.

    Args:
        mean: ``(K, R, Zl, TF, 2)`` and cov ``(K, R, Zl, TF, 2, 2)`` position Gaussians.
        fut_local: ``(K|1, R, TF, 2)`` true future in the agent frame, metres.
        logits_q, logits_p: ``(K, R, Zl)`` posterior and prior logits.
        weight: ``(K, R)`` 1 for rows that count, 0 for padding.
        kl_min: floor of the batch-mean KL per member (free bits), nats.
    """
    logn = gaussian_log_prob(fut_local[:, :, None], mean, cov)  # (K, R, Zl, TF)
    log_q = torch.log_softmax(logits_q, -1)[..., None]
    ll_t = torch.logsumexp(log_q + logn, 2).clamp(max=LOG_P_MAX)  # (K, R, TF)
    n = weight.sum(1).clamp_min(1.0)
    ll = (ll_t.sum(-1) * weight).sum(1) / n
    kl = (categorical_kl(logits_q, logits_p) * weight).sum(1) / n
    return ElboTerms(ll, kl, kl.clamp_min(kl_min), batch_mutual_information(logits_p, weight))
