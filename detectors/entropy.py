"""Closed-form entropies behind the uncertainty scores (pure numpy, no predguard types).

- :func:`entropy`: Shannon entropy of categorical distributions (maneuver scores).
- :func:`gaussian_entropy`: the entropy of a bivariate Gaussian fitted to sets of predicted
  positions, with a covariance floor (trajectory scores, paper eqs. 8-9).
"""

from __future__ import annotations

import math

import numpy as np

COV_FLOOR_M2 = 1e-4
"""Added to the diagonal of every fitted position covariance, m^2."""

TRAJ_MAX_VAR_M2 = 1e4
"""Per-axis variance at which trajectory entropies are capped, m^2."""

_GAUSS_CONST = math.log(2.0 * math.pi) + 1.0
TRAJ_ENTROPY_MIN = _GAUSS_CONST + math.log(COV_FLOOR_M2)
"""Entropy of a set of identical positions (the covariance floor alone), nats."""
TRAJ_ENTROPY_MAX = _GAUSS_CONST + math.log(TRAJ_MAX_VAR_M2 + COV_FLOOR_M2)
"""Cap and fail-safe maximum of every trajectory entropy score, nats."""


def entropy(p: np.ndarray, axis: int = -1) -> np.ndarray:
    """Shannon entropy in nats along ``axis``; ``0 ln 0 = 0``."""
    return -np.sum(p * np.log(np.maximum(p, 1e-300)), axis=axis)


def gaussian_entropy(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Entropy (nats) of the bivariate Gaussian fitted to sets of positions.

    Args:
        x, y: ``(M, ...)`` coordinates in metres of M positions per set (set axis first,
            where numpy reduces fastest).

    Returns:
        ``(...)`` ``ln(2 pi) + 1 + 0.5 ln|Sigma + eps I|`` with the maximum-likelihood
        covariance ``Sigma`` (divided by M) and ``eps =`` :data:`COV_FLOOR_M2`.
    """
    m = x.shape[0]
    dx = x - x.mean(axis=0)
    dy = y - y.mean(axis=0)
    # work with M * Sigma; |Sigma + eps I| = |M Sigma + M eps I| / M^2
    sxx = (dx * dx).sum(axis=0) + COV_FLOOR_M2 * m
    syy = (dy * dy).sum(axis=0) + COV_FLOOR_M2 * m
    sxy = (dx * dy).sum(axis=0)
    return (_GAUSS_CONST - math.log(m)) + 0.5 * np.log(sxx * syy - sxy * sxy)
