"""Evidential deep learning (EDL) maneuver head (Sensoy et al., NeurIPS 2018).

The EDL model is a single GRIP+++ network (``K = 1``) whose maneuver head outputs evidence
``e = softplus(scores) >= 0``; the Dirichlet parameters are ``alpha = e + 1`` and the expected
class probabilities ``alpha / sum(alpha)`` (paper eq. 3). Its loss is the MSE-based EDL loss
(Sensoy eq. 5) plus the KL divergence of the "misleading evidence" Dirichlet
``alpha_tilde = y + (1 - y) * alpha`` from the uniform ``Dir(1)``, weighted by the annealing
factor ``min(1, epoch / annealing_epochs)``.
"""

from __future__ import annotations

import torch

from predictors.base import Z
from predictors.grip.model import GripNet
from predictors.grip.predictor import GripPredictor, evidence


def annealing_factor(epoch: int, annealing_epochs: int) -> float:
    """KL weight ``min(1, epoch / annealing_epochs)`` (``epoch`` counted from 0)."""
    if annealing_epochs <= 0:
        return 1.0
    return min(1.0, epoch / annealing_epochs)


def kl_to_uniform(alpha: torch.Tensor) -> torch.Tensor:
    """``KL(Dir(alpha) || Dir(1, ..., 1))`` over the last axis: ``(..., Z) -> (...)``."""
    total = alpha.sum(-1)
    z = alpha.shape[-1]
    return (
        torch.lgamma(total)
        - torch.lgamma(torch.tensor(float(z)))
        - torch.lgamma(alpha).sum(-1)
        + ((alpha - 1.0) * (torch.digamma(alpha) - torch.digamma(total)[..., None])).sum(-1)
    )


def edl_loss(
    scores: torch.Tensor, labels: torch.Tensor, epoch: int, annealing_epochs: int
) -> torch.Tensor:
    """Per-sample EDL loss (MSE form with the annealed KL term).

    Args:
        scores: ``(..., Z)`` raw head outputs (evidence before softplus).
        labels: ``(...)`` int maneuver index (must be valid, ``0 <= label < Z``).
        epoch: current epoch of the classification stage (0-based).
        annealing_epochs: epochs until the KL weight reaches 1.

    Returns:
        ``(...)`` loss per sample.
    """
    alpha = evidence(scores) + 1.0
    y = torch.nn.functional.one_hot(labels, Z).to(alpha.dtype)
    total = alpha.sum(-1, keepdim=True)
    p = alpha / total
    mse = ((y - p) ** 2 + p * (1.0 - p) / (total + 1.0)).sum(-1)
    alpha_tilde = y + (1.0 - y) * alpha
    return mse + annealing_factor(epoch, annealing_epochs) * kl_to_uniform(alpha_tilde)


def make_edl_predictor(net: GripNet) -> GripPredictor:
    """The EDL model behind the ``Predictor`` protocol: ``K = 1`` with ``alpha`` set."""
    if net.members != 1:
        raise ValueError(f"the EDL model has one member, got {net.members}")
    return GripPredictor(net, evidential=True, name="grip_edl")
