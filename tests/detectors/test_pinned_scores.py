"""Score values pinned across the generalisation of the detector to any mode count Z.

The pinned literals were computed by the code on ``main`` at commit e0c14e0, before the
scores were rewritten for any Z and before scipy's digamma replaced the hand-written one
(the same prediction, the same scores). Every value must stay identical bit for bit, except
``DE_edl`` / ``MI_edl``, whose digamma now comes from scipy (the hand-written one agreed with
it to 1e-10; the values move by about 3e-14). The values are in ``pinned_scores_ensemble``
and ``pinned_scores_edl``.
"""

import numpy as np

from detectors.detector import FailureDetector
from predictors.base import Prediction
from tests.detectors.pinned_scores_edl import EDL
from tests.detectors.pinned_scores_ensemble import (
    ENSEMBLE,
    ENSEMBLE_FLOAT32,
    ENSEMBLE_TRUE_MANEUVER,
)


def pinned_predictions() -> tuple[Prediction, Prediction, np.ndarray]:
    """A fixed random Z = 4, T = 6 ensemble (K = 5, N = 6; agent 4 invalid, agent 5 with a
    NaN), an EDL prediction (K = 1) and a true maneuver per agent."""
    rng = np.random.default_rng(20261217)
    k, n, z, t = 5, 6, 4, 6
    probs = rng.dirichlet(np.full(z, 0.7), size=(k, n))
    traj = np.cumsum(rng.normal(scale=1.5, size=(k, n, z, t, 2)), axis=3)
    valid = np.ones(n, bool)
    valid[4] = False
    traj[2, 5, 1, 3, 0] = np.nan
    ens = Prediction(probs, traj, valid, np.arange(n) + 10)
    alpha = 1.0 + rng.gamma(1.5, 3.0, size=(1, n, z))
    edl = Prediction(
        alpha / alpha.sum(-1, keepdims=True), traj[:1], np.ones(n, bool), np.arange(n), alpha=alpha
    )
    return ens, edl, np.array([0, 3, -1, 2, 1, 0])


DIGAMMA_SCORES = {"DE_edl", "MI_edl"}


def check(scores, expected: dict) -> None:
    assert set(scores) == set(expected)
    for name, values in expected.items():
        got = np.asarray(scores[name])
        if name in DIGAMMA_SCORES:
            np.testing.assert_allclose(got, values, rtol=0, atol=1e-12, err_msg=name)
        else:
            np.testing.assert_array_equal(got, np.array(values), err_msg=name)


def test_scores_equal_the_values_of_main_before_the_generalisation():
    ens, edl, tm = pinned_predictions()
    check(FailureDetector().score(ens), ENSEMBLE)
    check(FailureDetector(["APE_z", "FPE_z"]).score(ens, tm), ENSEMBLE_TRUE_MANEUVER)
    check(FailureDetector().score(edl), EDL)
    ens32 = Prediction(
        ens.probs.astype(np.float32), ens.traj.astype(np.float32), ens.valid, ens.ids
    )
    check(FailureDetector().score(ens32), ENSEMBLE_FLOAT32)
