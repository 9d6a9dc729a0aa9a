"""Named uncertainty scores of the paper (section III-D), one function each, in a registry.

Every score maps a :class:`~predictors.base.Prediction` with any number of modes ``Z`` and
future frames ``T`` (and, for the offline variant of the mode-conditioned trajectory scores,
the true mode) to one ``(N,)`` float64 value per agent; higher means more uncertain. Each
declares what it needs (:class:`Needs`) and its fail-safe maximum, computed from the scored
prediction's own ``Z`` where it depends on it (``ln Z``, ``-1 / Z``); invalid or non-finite
agents receive it (see :meth:`ScoreSpec.compute`). Scores that combine mode ``z`` across
members (the member-mean probabilities, ``APE_z``, ``APE_avg``) need the modes to be aligned
across members (:attr:`Prediction.modes_aligned`: named maneuvers, or ``K = 1``); for the
latent modes of a Trajectron++ ensemble or the clusters of PGP members that leaves ``DE``,
``APE_all``, ``APE_maxp``, ``meanAPE`` and ``meanFPE`` (with ``K = 1``: every score), the
trajectory scores of the paper's Tables VII and VIII.

Adding a score is one function plus one ``register(ScoreSpec(...))`` line at the bottom.

Maneuver stage (natural log throughout):

- deep ensemble, on ``probs (K, N, Z)``: ``TE`` (eq. 4, entropy of the member-mean
  probabilities, at most ``ln Z``), ``DE`` (eq. 5, mean member entropy), ``MI = TE - DE``
  (eq. 6), ``NMaP`` (negative max of the mean probabilities, at most ``-1 / Z``). With
  ``K = 1`` (a single member, e.g. ``pred.member(k)``) TE = DE is the entropy of that member
  and NMaP its negative max.
- evidential (EDL), on ``alpha (K, N, Z)``: ``TE_edl`` (entropy of the expected probabilities
  ``alpha / S``), ``DE_edl`` (expected entropy under the Dirichlet, closed form
  ``sum_z (alpha_z / S) (psi(S + 1) - psi(alpha_z + 1))``), ``MI_edl = TE_edl - DE_edl``,
  ``NMaP_edl`` and ``u = Z / S`` (eq. 7), ``S = sum_z alpha_z``. With ``K > 1`` EDL members,
  expected probabilities and DE / u are averaged over members.

Trajectory stage (eqs. 8-9): the entropy of a bivariate Gaussian fitted to a set of
predicted positions at each future time (:func:`detectors.entropy.gaussian_entropy`, with a
1 cm covariance floor); APE is the mean over the T future times, FPE the value at the last
one; values are capped at :data:`TRAJ_ENTROPY_MAX`, also their fail-safe maximum. Sets:

- ``APE_z`` / ``FPE_z``: the K member trajectories under one mode per agent: the true one
  when a true mode is given (offline; ``true_maneuver`` for named maneuvers, ``true_mode``
  for any modes; entries ``-1`` fall back), otherwise the most likely one online (argmax of
  the member-mean probabilities).
- ``APE_avg`` / ``FPE_avg``: the member-averaged trajectories of the Z modes.
- ``APE_all`` / ``FPE_all``: all K x Z trajectories.
- ``APE_maxp`` / ``FPE_maxp``: each member's most probable trajectory (K positions).
- ``meanAPE`` / ``meanFPE``: per member the APE / FPE across its Z modes, averaged over
  members (with ``K = 1``: the APE / FPE of the model's Z trajectories).
- ``APE_samples`` / ``FPE_samples``: per member the APE / FPE of its S sampled trajectories
  (``pred.samples``), averaged over members.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np
from scipy.special import digamma

from detectors.base import DetectorError
from detectors.entropy import COV_FLOOR_M2 as COV_FLOOR_M2  # re-exported for callers
from detectors.entropy import TRAJ_ENTROPY_MAX, entropy, gaussian_entropy
from detectors.entropy import TRAJ_ENTROPY_MIN as TRAJ_ENTROPY_MIN
from detectors.entropy import TRAJ_MAX_VAR_M2 as TRAJ_MAX_VAR_M2
from detectors.registry import REGISTRY as REGISTRY  # re-exported: the registry API
from detectors.registry import Needs, ScoreSpec, Stage, register
from detectors.registry import get_score as get_score
from detectors.registry import score_names as score_names
from predictors.base import Prediction

# ----------------------------------------------------------------------------- helpers

_memo = threading.local()


@contextmanager
def sharing(pred: Prediction, true_mode: np.ndarray | None = None) -> Iterator[None]:
    """Share intermediate arrays between the scores of ``pred`` computed inside this block.

    Outside the block every score computes from scratch; inside it, scores of the *same*
    ``pred`` / ``true_mode`` objects reuse the member-mean probabilities, the per-time
    entropies and so on (the detector scores every agent, every step). Do not modify the
    arrays of ``pred`` inside the block.
    """
    previous = getattr(_memo, "slot", None)
    _memo.slot = (pred, true_mode, {})
    try:
        yield
    finally:
        _memo.slot = previous


def _shared(pred: Prediction, tm: np.ndarray | None, key: str, make: Callable[[], np.ndarray]):
    slot = getattr(_memo, "slot", None)
    if slot is None or slot[0] is not pred or slot[1] is not tm:
        return make()
    cache = slot[2]
    if key not in cache:
        cache[key] = make()
    return cache[key]


def _mean_probs(pred: Prediction) -> np.ndarray:
    """``(N, Z)`` member-mean probabilities (:meth:`Prediction.mean_probs`)."""
    return _shared(pred, None, "mean_probs", pred.mean_probs)


def _coords(pred: Prediction) -> np.ndarray:
    """``(2, Z, K, N, T)`` trajectory coordinates, set axes first (shared transpose)."""

    def make() -> np.ndarray:
        return np.ascontiguousarray(pred.traj.transpose(4, 2, 0, 1, 3))

    return _shared(pred, None, "coords", make)


def _chosen_mode(pred: Prediction, true_mode: np.ndarray | None) -> np.ndarray:
    """``(N,)`` mode per agent: the true one where given (>= 0), else the most likely one."""
    predicted = np.argmax(_mean_probs(pred), axis=-1)  # as Prediction.top_mode, shared
    if true_mode is None:
        return predicted
    tm = np.asarray(true_mode)
    if tm.shape != predicted.shape:
        raise DetectorError(
            f"true_maneuver / true_mode must be ({predicted.shape[0]},), got {tm.shape}"
        )
    z = pred.num_modes
    if tm.size and (tm.min() < -1 or tm.max() >= z):
        raise DetectorError(
            f"true_maneuver / true_mode must index the {z} modes (or be -1 for unknown)"
        )
    return np.where(tm >= 0, tm, predicted)


def _expected_probs(pred: Prediction) -> np.ndarray:
    """``(K, N, Z)`` Dirichlet means ``alpha / S``."""
    return _shared(pred, None, "edl_p", lambda: pred.alpha / pred.alpha.sum(-1, keepdims=True))


# ------------------------------------------------------------------ maneuver, ensemble


def total_entropy(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    """TE, eq. 4."""
    return _shared(pred, None, "TE", lambda: entropy(_mean_probs(pred)))


def data_entropy(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    """DE, eq. 5."""
    return _shared(pred, None, "DE", lambda: entropy(pred.probs).mean(axis=0))


def mutual_information(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    """MI = TE - DE, eq. 6 (clipped at 0 against round-off)."""
    return np.maximum(total_entropy(pred) - data_entropy(pred), 0.0)


def neg_max_prob(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    """NMaP: minus the largest member-mean probability."""
    return -_mean_probs(pred).max(axis=-1)


# ----------------------------------------------------------------------- maneuver, EDL


def edl_total_entropy(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    """TE_edl: entropy of the (member-mean) expected probabilities."""
    return _shared(pred, None, "TE_edl", lambda: entropy(_expected_probs(pred).mean(axis=0)))


def _edl_data_entropy(pred: Prediction) -> np.ndarray:
    alpha = pred.alpha
    s = alpha.sum(axis=-1, keepdims=True)
    expected = _expected_probs(pred) * (digamma(s + 1.0) - digamma(alpha + 1.0))
    return expected.sum(axis=-1).mean(axis=0)


def edl_data_entropy(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    """DE_edl: expected entropy under the Dirichlet, closed form, averaged over members."""
    return _shared(pred, None, "DE_edl", lambda: _edl_data_entropy(pred))


def edl_mutual_information(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    """MI_edl = TE_edl - DE_edl (clipped at 0 against round-off)."""
    return np.maximum(edl_total_entropy(pred) - edl_data_entropy(pred), 0.0)


def edl_neg_max_prob(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    """NMaP_edl: minus the largest expected probability."""
    return -_expected_probs(pred).mean(axis=0).max(axis=-1)


def edl_vacuity(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    """u = Z / sum(alpha), eq. 7, averaged over members."""
    return (pred.num_modes / pred.alpha.sum(axis=-1)).mean(axis=0)


# -------------------------------------------------------------------------- trajectory
# Each ``_entropy_*`` is the (N, T) per-time entropy of one position set; APE averages it
# over the future times, FPE takes the last one.


def _entropy_z(pred: Prediction, tm: np.ndarray | None) -> np.ndarray:
    """The K member positions under one mode per agent."""

    def make() -> np.ndarray:
        z = _chosen_mode(pred, tm)
        agents = np.arange(z.shape[0])
        c = _coords(pred).transpose(0, 2, 1, 3, 4)  # (2, K, Z, N, T)
        return gaussian_entropy(c[0][:, z, agents], c[1][:, z, agents])  # sets of K

    return _shared(pred, tm, "H_z", make)


def _entropy_avg(pred: Prediction) -> np.ndarray:
    """The Z member-averaged trajectories (modes aligned across members)."""

    def make() -> np.ndarray:
        c = _coords(pred)
        return gaussian_entropy(c[0].mean(axis=1), c[1].mean(axis=1))  # sets of Z

    return _shared(pred, None, "H_avg", make)


def _entropy_all(pred: Prediction) -> np.ndarray:
    """All K x Z trajectories."""

    def make() -> np.ndarray:
        c = _coords(pred)
        flat = c.reshape(2, c.shape[1] * c.shape[2], *c.shape[3:])  # (2, Z * K, N, T)
        return gaussian_entropy(flat[0], flat[1])

    return _shared(pred, None, "H_all", make)


def _entropy_maxp(pred: Prediction) -> np.ndarray:
    """Each member's most probable trajectory (K positions)."""

    def make() -> np.ndarray:
        best = np.argmax(pred.probs, axis=-1)  # (K, N)
        k, n = best.shape
        members = np.arange(k)[:, None]
        agents = np.arange(n)[None, :]
        c = _coords(pred)
        return gaussian_entropy(c[0][best, members, agents], c[1][best, members, agents])

    return _shared(pred, None, "H_maxp", make)


def _entropy_members(pred: Prediction) -> np.ndarray:
    """``(K, N, T)`` per-member entropy across its Z modes."""

    def make() -> np.ndarray:
        c = _coords(pred)
        return gaussian_entropy(c[0], c[1])  # sets of Z, per member

    return _shared(pred, None, "H_members", make)


def _entropy_samples(pred: Prediction) -> np.ndarray:
    """``(K, N, T)`` per-member entropy across its S sampled positions."""

    def make() -> np.ndarray:
        c = np.ascontiguousarray(pred.samples.transpose(4, 2, 0, 1, 3))  # (2, S, K, N, T)
        return gaussian_entropy(c[0], c[1])  # sets of S, per member

    return _shared(pred, None, "H_samples", make)


def ape_z(pred: Prediction, tm: np.ndarray | None = None) -> np.ndarray:
    return _entropy_z(pred, tm).mean(axis=-1)


def fpe_z(pred: Prediction, tm: np.ndarray | None = None) -> np.ndarray:
    return _entropy_z(pred, tm)[:, -1]


def ape_avg(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    return _entropy_avg(pred).mean(axis=-1)


def fpe_avg(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    return _entropy_avg(pred)[:, -1]


def ape_all(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    return _entropy_all(pred).mean(axis=-1)


def fpe_all(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    return _entropy_all(pred)[:, -1]


def ape_maxp(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    return _entropy_maxp(pred).mean(axis=-1)


def fpe_maxp(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    return _entropy_maxp(pred)[:, -1]


def mean_ape(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    return _entropy_members(pred).mean(axis=2).mean(axis=0)


def mean_fpe(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    return _entropy_members(pred)[:, :, -1].mean(axis=0)


def ape_samples(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    return _entropy_samples(pred).mean(axis=2).mean(axis=0)


def fpe_samples(pred: Prediction, _tm: np.ndarray | None = None) -> np.ndarray:
    return _entropy_samples(pred)[:, :, -1].mean(axis=0)


# ---------------------------------------------------------------------------- registry

_M, _T = Stage.MANEUVER, Stage.TRAJECTORY
_ENS, _A, _TR, _TM = Needs.ENSEMBLE, Needs.ALPHA, Needs.TRAJECTORIES, Needs.TRUE_MANEUVER
_AL, _S = Needs.ALIGNED_MODES, Needs.SAMPLES
_HMAX = TRAJ_ENTROPY_MAX


def _ln(z: int) -> float:
    """The entropy of the uniform distribution over ``z`` modes, nats."""
    return math.log(z)


def _neg_uniform(z: int) -> float:
    """Minus the probability of each of ``z`` equally likely modes."""
    return -1.0 / z


_NONE = Needs.NOTHING
register(ScoreSpec("TE", total_entropy, _AL, _ln, _M, "total entropy, eq. 4"))
register(ScoreSpec("DE", data_entropy, _NONE, _ln, _M, "data entropy, eq. 5"))
register(ScoreSpec("MI", mutual_information, _ENS | _AL, _ln, _M, "mutual information, eq. 6"))
register(ScoreSpec("NMaP", neg_max_prob, _AL, _neg_uniform, _M, "negative max prob."))
register(ScoreSpec("TE_edl", edl_total_entropy, _A | _AL, _ln, _M, "EDL total entropy"))
register(ScoreSpec("DE_edl", edl_data_entropy, _A, _ln, _M, "EDL expected entropy"))
register(ScoreSpec("MI_edl", edl_mutual_information, _A | _AL, _ln, _M, "EDL mutual information"))
register(
    ScoreSpec("NMaP_edl", edl_neg_max_prob, _A | _AL, _neg_uniform, _M, "EDL negative max prob.")
)
register(ScoreSpec("u", edl_vacuity, _A, 1.0, _M, "EDL vacuity Z / S, eq. 7"))
_ZNEEDS = _ENS | _TR | _TM | _AL
register(ScoreSpec("APE_z", ape_z, _ZNEEDS, _HMAX, _T, "APE of K members, one mode"))
register(ScoreSpec("FPE_z", fpe_z, _ZNEEDS, _HMAX, _T, "FPE of K members, one mode"))
register(ScoreSpec("APE_avg", ape_avg, _TR | _AL, _HMAX, _T, "APE of member-mean trajectories"))
register(ScoreSpec("FPE_avg", fpe_avg, _TR | _AL, _HMAX, _T, "FPE of member-mean trajectories"))
register(ScoreSpec("APE_all", ape_all, _TR, _HMAX, _T, "APE of all K x Z trajectories"))
register(ScoreSpec("FPE_all", fpe_all, _TR, _HMAX, _T, "FPE of all K x Z trajectories"))
register(ScoreSpec("APE_maxp", ape_maxp, _ENS | _TR, _HMAX, _T, "APE of members' top trajectory"))
register(ScoreSpec("FPE_maxp", fpe_maxp, _ENS | _TR, _HMAX, _T, "FPE of members' top trajectory"))
register(ScoreSpec("meanAPE", mean_ape, _TR, _HMAX, _T, "mean over members of APE over Z"))
register(ScoreSpec("meanFPE", mean_fpe, _TR, _HMAX, _T, "mean over members of FPE over Z"))
register(ScoreSpec("APE_samples", ape_samples, _S, _HMAX, _T, "mean over members of APE over S"))
register(ScoreSpec("FPE_samples", fpe_samples, _S, _HMAX, _T, "mean over members of FPE over S"))
