"""Offline evaluation of failure detectors (paper section IV-A.3): AUROC, cut-off curves, AUCOC,
the improvement score IS (footnote 1), AURC, and the paper's trajectory errors.

Conventions:

- **AUROC**: misclassified samples are the positives, higher score = more likely a failure.
  Rank-based (Mann-Whitney U with midranks for ties), equal to
  ``sklearn.metrics.roc_auc_score(positives, scores)``; NaN when only one class is present.
- **Cut-off curve**: for each fraction ``r`` of the grid :data:`CUTOFF_GRID` (``r = i / 1000``,
  ``i = 0 .. 999``, i.e. a fine grid over [0, 1)) remove the ``floor(r n)`` samples with the
  highest score and take the mean metric of the ``n - floor(r n) >= 1`` remaining ones
  (accuracy for the maneuver stage, an error for the trajectory stage). Ties: when the cut
  falls inside a group of equal scores, the kept part of the group contributes its group
  mean, i.e. the expectation over a random order within ties (deterministic and independent
  of the input order).
- **Optimal curve**: the cut-off curve ranked by the true per-sample metric (failures /
  largest errors removed first). **Random curve**: its exact expectation, the overall mean at
  every ``r`` (the mean of a uniformly random subset equals the population mean), so no
  permutations are sampled.
- **AUCOC**: trapezoid area of the curve over the grid divided by the grid's span, i.e. the
  curve's mean height (the area it would have over [0, 1]); AUCOC of the random curve is the
  overall mean. Higher is better for accuracy, lower for errors.
- **IS** = (AUCOC_random - AUCOC_score) / (AUCOC_random - AUCOC_optimal): 1 for a perfect
  ranking, about 0 for a random one, the same formula for accuracy and errors.
- **AURC**: area under the risk-coverage curve, the mean over every coverage ``k / n``
  (``k = 1 .. n``) of the mean risk of the ``k`` lowest-score samples (risk = 1 - correct, or
  the error), ties as above. Lower is better.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from detectors.base import DetectorError
from predictors.base import Prediction

CUTOFF_GRID = np.arange(1000) / 1000.0
"""Fractions r of samples removed, over [0, 1)."""

MANEUVER_METRIC = "accuracy"
TRAJECTORY_ERRORS: tuple[str, ...] = (
    "minADE_z",
    "meanADE_z",
    "ADE_z_avg",
    "minFDE_z",
    "meanFDE_z",
    "FDE_z_avg",
    "minADE",
    "minFDE",
)
"""Per-sample trajectory errors of :func:`trajectory_errors`, metres."""


def _as_1d(name: str, a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 1:
        raise DetectorError(f"{name} must be one value per sample (M,), got shape {a.shape}")
    if not np.isfinite(a).all():
        raise DetectorError(f"{name} has non-finite values")
    return a


def midranks(x: np.ndarray) -> np.ndarray:
    """1-based ranks of ``x`` with ties given the mean of their ranks."""
    x = np.asarray(x, dtype=np.float64)
    order = np.argsort(x, kind="mergesort")
    sorted_x = x[order]
    new = np.r_[True, sorted_x[1:] != sorted_x[:-1]] if x.size else np.zeros(0, bool)
    starts = np.flatnonzero(new)
    ends = np.r_[starts[1:], x.size]
    group = np.cumsum(new) - 1
    ranks = np.empty(x.size, dtype=np.float64)
    ranks[order] = 0.5 * (starts + ends + 1)[group]
    return ranks


def auroc(scores: np.ndarray, positives: np.ndarray) -> float:
    """Area under the ROC curve of ``scores`` for detecting ``positives``.

    Args:
        scores: ``(M,)`` higher = more likely positive.
        positives: ``(M,)`` bool, e.g. ``~correct`` (misclassified samples).

    Returns:
        The Mann-Whitney AUC with midranks (ties count one half); NaN with one class only.
    """
    s = _as_1d("scores", scores)
    pos = np.asarray(positives, dtype=bool)
    if pos.shape != s.shape:
        raise DetectorError(f"positives must be {s.shape}, got {pos.shape}")
    n_pos = int(pos.sum())
    n_neg = s.size - n_pos
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    rank_sum = float(midranks(s)[pos].sum())
    return (rank_sum - n_pos * (n_pos + 1) / 2.0) / (n_pos * n_neg)


def kept_means(metric: np.ndarray, score: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Mean ``metric`` of the ``keep[j]`` lowest-score samples (expectation over ties).

    Args:
        metric: ``(M,)`` per-sample metric.
        score: ``(M,)`` uncertainty; the highest are removed first.
        keep: ``(J,)`` int counts in ``1 .. M``.
    """
    m_all = _as_1d("metric", metric)
    s_all = _as_1d("score", score)
    if m_all.shape != s_all.shape:
        raise DetectorError(f"metric {m_all.shape} and score {s_all.shape} differ in length")
    n = s_all.size
    keep = np.asarray(keep, dtype=np.int64)
    if n == 0 or keep.min() < 1 or keep.max() > n:
        raise DetectorError(f"keep counts must be in 1..{n}")
    order = np.argsort(s_all, kind="mergesort")
    s = s_all[order]
    prefix = np.r_[0.0, np.cumsum(m_all[order])]
    new = np.r_[True, s[1:] != s[:-1]]
    starts = np.flatnonzero(new)
    ends = np.r_[starts[1:], n]
    group_mean = (prefix[ends] - prefix[starts]) / (ends - starts)
    group = np.cumsum(new) - 1
    g = group[keep - 1]  # the tie group of the last kept sample
    a = starts[g]
    return (prefix[a] + (keep - a) * group_mean[g]) / keep


def cutoff_curve(
    metric: np.ndarray, score: np.ndarray, grid: np.ndarray = CUTOFF_GRID
) -> np.ndarray:
    """``(G,)`` mean metric of the data left after removing the fraction ``grid`` of highest
    scores (see the module docstring)."""
    n = np.asarray(metric).shape[0]
    if n == 0:
        raise DetectorError("no samples for a cut-off curve")
    keep = n - np.floor(np.asarray(grid) * n).astype(np.int64)
    return kept_means(metric, score, np.maximum(keep, 1))


def optimal_curve(
    metric: np.ndarray, higher_is_better: bool, grid: np.ndarray = CUTOFF_GRID
) -> np.ndarray:
    """The cut-off curve ranked by the true metric (worst samples removed first)."""
    m = _as_1d("metric", metric)
    return cutoff_curve(m, -m if higher_is_better else m, grid)


def random_curve(metric: np.ndarray, grid: np.ndarray = CUTOFF_GRID) -> np.ndarray:
    """The expected cut-off curve of a random ranking: the overall mean at every ``r``."""
    return np.full(np.asarray(grid).shape, _as_1d("metric", metric).mean())


def aucoc(curve: np.ndarray, grid: np.ndarray = CUTOFF_GRID) -> float:
    """Area under a cut-off curve, normalised by the grid's span (the curve's mean height)."""
    grid = np.asarray(grid, dtype=np.float64)
    curve = np.asarray(curve, dtype=np.float64)
    span = grid[-1] - grid[0]
    if span <= 0:
        return float(curve[0])
    return float(np.sum(0.5 * (curve[1:] + curve[:-1]) * np.diff(grid)) / span)


def improvement_score(aucoc_score: float, aucoc_random: float, aucoc_optimal: float) -> float:
    """IS of footnote 1; NaN when optimal and random coincide (a constant metric)."""
    denom = aucoc_random - aucoc_optimal
    if abs(denom) < 1e-15:
        return float("nan")
    return (aucoc_random - aucoc_score) / denom


def aurc(risk: np.ndarray, score: np.ndarray) -> float:
    """Area under the risk-coverage curve (lower is better); risk = 1 - correct, or an error."""
    n = np.asarray(risk).shape[0]
    if n == 0:
        raise DetectorError("no samples for AURC")
    return float(kept_means(risk, score, np.arange(1, n + 1)).mean())


@dataclass(frozen=True)
class CutoffSummary:
    """AUCOC of every score, of the optimal and random rankings, and their IS."""

    metric_name: str
    higher_is_better: bool
    optimal: float
    random: float
    aucoc: dict[str, float]
    improvement: dict[str, float]
    aurc: dict[str, float]


def summarize_cutoff(
    metric_name: str,
    metric: np.ndarray,
    scores: dict[str, np.ndarray],
    higher_is_better: bool,
    grid: np.ndarray = CUTOFF_GRID,
) -> CutoffSummary:
    """AUCOC / IS / AURC of each score for one per-sample metric."""
    m = _as_1d(metric_name, metric)
    a_opt = aucoc(optimal_curve(m, higher_is_better, grid), grid)
    a_rand = float(m.mean())
    risk = 1.0 - m if higher_is_better else m
    a, imp, rc = {}, {}, {}
    for name, s in scores.items():
        a[name] = aucoc(cutoff_curve(m, s, grid), grid)
        imp[name] = improvement_score(a[name], a_rand, a_opt)
        rc[name] = aurc(risk, s)
    return CutoffSummary(metric_name, higher_is_better, a_opt, a_rand, a, imp, rc)


def maneuver_correct(pred: Prediction, label: np.ndarray) -> np.ndarray:
    """``(M,)`` bool: the most probable mode of ``pred`` (:meth:`Prediction.top_mode`, ``M``
    agents) equals ``label (M,)``."""
    return pred.top_mode() == np.asarray(label)


def trajectory_errors(
    traj: np.ndarray, future: np.ndarray, true_maneuver: np.ndarray
) -> dict[str, np.ndarray]:
    """The paper's per-sample displacement errors, metres.

    Args:
        traj: ``(K, M, Z, TF, 2)`` predicted positions.
        future: ``(M, TF, 2)`` true future positions (every frame present: targets only).
        true_maneuver: ``(M,)`` maneuver labels in ``0 .. Z - 1``.

    Returns:
        ``minADE_z``, ``meanADE_z`` (min / mean over the K member trajectories under the true
        maneuver), ``ADE_z_avg`` (of their member-average trajectory), the FDE counterparts,
        and ``minADE`` / ``minFDE`` over all K x Z trajectories; each ``(M,)``.
    """
    traj = np.asarray(traj, dtype=np.float64)
    future = np.asarray(future, dtype=np.float64)
    z = np.asarray(true_maneuver, dtype=np.int64)
    k, m = traj.shape[:2]
    if future.shape != (m, *traj.shape[3:]) or z.shape != (m,):
        raise DetectorError(
            f"future must be {(m, *traj.shape[3:])} and labels ({m},), got "
            f"{future.shape} and {z.shape}"
        )
    if m and (z.min() < 0 or z.max() >= traj.shape[2]):
        raise DetectorError("trajectory errors need a known true maneuver for every sample")
    traj_z = traj[:, np.arange(m), z]  # (K, M, TF, 2)
    disp = np.linalg.norm(traj_z - future[None], axis=-1)  # (K, M, TF)
    disp_avg = np.linalg.norm(traj_z.mean(axis=0) - future, axis=-1)  # (M, TF)
    disp_all = np.linalg.norm(traj - future[None, :, None], axis=-1)  # (K, M, Z, TF)
    ade = disp.mean(axis=-1)
    ade_all = disp_all.mean(axis=-1)
    return {
        "minADE_z": ade.min(axis=0),
        "meanADE_z": ade.mean(axis=0),
        "ADE_z_avg": disp_avg.mean(axis=-1),
        "minFDE_z": disp[..., -1].min(axis=0),
        "meanFDE_z": disp[..., -1].mean(axis=0),
        "FDE_z_avg": disp_avg[:, -1],
        "minADE": ade_all.min(axis=(0, 2)),
        "minFDE": disp_all[..., -1].min(axis=(0, 2)),
    }
