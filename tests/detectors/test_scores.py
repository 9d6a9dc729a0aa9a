"""Known answers for the uncertainty scores."""

import math

import numpy as np
import pytest

from detectors import scores as S
from detectors.base import DetectorError
from predictors.base import TF, Prediction, Z


def make_pred(probs, traj=None, alpha=None, valid=None):
    probs = np.asarray(probs, dtype=np.float64)
    k, n, _ = probs.shape
    if traj is None:
        traj = np.zeros((k, n, Z, TF, 2))
    if valid is None:
        valid = np.ones(n, bool)
    return Prediction(probs, traj, valid, np.arange(n), alpha=alpha)


def test_uniform_probs_give_ln4():
    pred = make_pred(np.full((5, 3, Z), 0.25))
    assert np.allclose(S.total_entropy(pred), math.log(4))
    assert np.allclose(S.data_entropy(pred), math.log(4))
    assert np.allclose(S.mutual_information(pred), 0.0)
    assert np.allclose(S.neg_max_prob(pred), -0.25)


def test_identical_members_give_zero_mi():
    rng = np.random.default_rng(0)
    p = rng.dirichlet(np.ones(Z), size=7)
    pred = make_pred(np.broadcast_to(p, (5, 7, Z)))
    assert np.allclose(S.mutual_information(pred), 0.0, atol=1e-12)
    assert np.allclose(S.total_entropy(pred), S.data_entropy(pred))


def test_one_hot_ensemble():
    p = np.zeros((5, 4, Z))
    p[:, np.arange(4), np.arange(4)] = 1.0
    pred = make_pred(p)
    assert np.allclose(S.total_entropy(pred), 0.0)
    assert np.allclose(S.data_entropy(pred), 0.0)
    assert np.allclose(S.neg_max_prob(pred), -1.0)


def test_disagreeing_one_hot_members_have_mi_equal_te():
    p = np.zeros((2, 1, Z))
    p[0, 0, 0] = p[1, 0, 1] = 1.0
    pred = make_pred(p)
    assert S.data_entropy(pred)[0] == pytest.approx(0.0)
    assert S.total_entropy(pred)[0] == pytest.approx(math.log(2))
    assert S.mutual_information(pred)[0] == pytest.approx(math.log(2))


def test_edl_scores_on_hand_computed_alpha():
    alpha = np.array([[[1.0, 1.0, 1.0, 1.0], [7.0, 1.0, 1.0, 1.0]]])  # (K=1, N=2, Z)
    pred = make_pred(alpha / alpha.sum(-1, keepdims=True), alpha=alpha)
    # flat Dirichlet: expected probs uniform, S = 4
    assert S.edl_total_entropy(pred)[0] == pytest.approx(math.log(4))
    # E[H] for alpha = 1: psi(5) - psi(2) = 1/2 + 1/3 + 1/4
    assert S.edl_data_entropy(pred)[0] == pytest.approx(1 / 2 + 1 / 3 + 1 / 4)
    assert S.edl_vacuity(pred)[0] == pytest.approx(1.0)
    # alpha = (7, 1, 1, 1): S = 10, p = (0.7, 0.1, 0.1, 0.1)
    p = np.array([0.7, 0.1, 0.1, 0.1])
    assert S.edl_total_entropy(pred)[1] == pytest.approx(-(p * np.log(p)).sum())
    h11 = 1 / 2 + 1 / 3 + 1 / 4 + sum(1 / j for j in range(5, 11))  # psi(11) - psi(2)
    h8 = sum(1 / j for j in range(8, 11))  # psi(11) - psi(8)
    assert S.edl_data_entropy(pred)[1] == pytest.approx(0.7 * h8 + 3 * 0.1 * h11)
    assert S.edl_vacuity(pred)[1] == pytest.approx(0.4)
    assert S.edl_neg_max_prob(pred)[1] == pytest.approx(-0.7)
    mi = S.edl_mutual_information(pred)
    assert np.allclose(mi, S.edl_total_entropy(pred) - S.edl_data_entropy(pred))
    assert (mi > 0).all()


def test_gaussian_entropy_matches_closed_form():
    rng = np.random.default_rng(1)
    cov = np.array([[2.0, 0.6], [0.6, 0.5]])
    pts = rng.multivariate_normal([3.0, -1.0], cov, size=200000)
    h = S.gaussian_entropy(pts[:, 0], pts[:, 1])
    sample_cov = np.cov(pts.T, bias=True) + S.COV_FLOOR_M2 * np.eye(2)
    closed = math.log(2 * math.pi) + 1 + 0.5 * math.log(np.linalg.det(sample_cov))
    assert h == pytest.approx(closed, abs=1e-9)
    # and the population entropy of the generating Gaussian, within sampling error
    population = math.log(2 * math.pi) + 1 + 0.5 * math.log(np.linalg.det(cov))
    assert h == pytest.approx(population, abs=0.01)


def test_identical_positions_give_the_floor_entropy():
    traj = np.ones((5, 2, Z, TF, 2))
    pred = make_pred(np.full((5, 2, Z), 0.25), traj=traj)
    for fn in (S.ape_z, S.fpe_z, S.ape_avg, S.ape_all, S.ape_maxp, S.mean_ape):
        assert np.allclose(fn(pred), S.TRAJ_ENTROPY_MIN)


def brute_entropy(points):
    c = points - points.mean(0)
    cov = c.T @ c / len(points) + S.COV_FLOOR_M2 * np.eye(2)
    return math.log(2 * math.pi) + 1 + 0.5 * math.log(np.linalg.det(cov))


def test_trajectory_variants_match_their_definitions():
    rng = np.random.default_rng(2)
    k, n = 5, 6
    probs = rng.dirichlet(np.ones(Z), size=(k, n))
    traj = rng.normal(size=(k, n, Z, TF, 2)) * rng.uniform(0.1, 3, size=(1, n, 1, 1, 1))
    pred = make_pred(probs, traj=traj)
    tm = np.array([0, 1, 2, 3, -1, 2])
    zs = np.where(tm >= 0, tm, probs.mean(0).argmax(-1))
    online = probs.mean(0).argmax(-1)
    ts = range(TF)
    for a in range(n):
        hz = np.array([brute_entropy(traj[:, a, zs[a], t]) for t in ts])
        assert S.ape_z(pred, tm)[a] == pytest.approx(hz.mean())
        assert S.fpe_z(pred, tm)[a] == pytest.approx(hz[-1])
        hz_on = np.array([brute_entropy(traj[:, a, online[a], t]) for t in ts])
        assert S.ape_z(pred)[a] == pytest.approx(hz_on.mean())
        havg = np.array([brute_entropy(traj[:, a, :, t].mean(0)) for t in ts])
        assert S.ape_avg(pred)[a] == pytest.approx(havg.mean())
        assert S.fpe_avg(pred)[a] == pytest.approx(havg[-1])
        hall = np.array([brute_entropy(traj[:, a, :, t].reshape(-1, 2)) for t in ts])
        assert S.ape_all(pred)[a] == pytest.approx(hall.mean())
        assert S.fpe_all(pred)[a] == pytest.approx(hall[-1])
        best = probs[:, a].argmax(-1)
        hmax = np.array([brute_entropy(traj[np.arange(k), a, best, t]) for t in ts])
        assert S.ape_maxp(pred)[a] == pytest.approx(hmax.mean())
        assert S.fpe_maxp(pred)[a] == pytest.approx(hmax[-1])
        hmem = np.array([[brute_entropy(traj[j, a, :, t]) for t in ts] for j in range(k)])
        assert S.mean_ape(pred)[a] == pytest.approx(hmem.mean())
        assert S.mean_fpe(pred)[a] == pytest.approx(hmem[:, -1].mean())


def test_sharing_gives_the_same_values():
    rng = np.random.default_rng(3)
    pred = make_pred(rng.dirichlet(np.ones(Z), size=(5, 9)), traj=rng.normal(size=(5, 9, Z, TF, 2)))
    plain = {n: s.compute(pred) for n, s in S.REGISTRY.items() if s.applicable(pred)}
    with S.sharing(pred):
        shared = {n: s.compute(pred) for n, s in S.REGISTRY.items() if s.applicable(pred)}
    for name in plain:
        np.testing.assert_array_equal(plain[name], shared[name])


def test_registry_rejects_duplicates_and_lists_names_on_unknown():
    with pytest.raises(DetectorError, match="already registered"):
        S.register(S.REGISTRY["TE"])
    with pytest.raises(DetectorError, match="registered scores: TE, DE, MI") as err:
        S.get_score("nope")
    assert "APE_z" in str(err.value)


def test_needs_and_applicability():
    single = make_pred(np.full((1, 2, Z), 0.25))
    ensemble = make_pred(np.full((5, 2, Z), 0.25))
    assert not S.REGISTRY["MI"].applicable(single)
    assert S.REGISTRY["MI"].applicable(ensemble)
    assert S.REGISTRY["DE"].applicable(single)
    assert not S.REGISTRY["u"].applicable(ensemble)
    assert S.Needs.TRUE_MANEUVER in S.REGISTRY["APE_z"].needs
    assert S.Needs.TRAJECTORIES in S.REGISTRY["APE_all"].needs


def test_compute_is_fail_safe():
    rng = np.random.default_rng(4)
    probs = rng.dirichlet(np.ones(Z), size=(5, 4))
    traj = rng.normal(size=(5, 4, Z, TF, 2))
    probs[2, 1, 0] = np.nan  # agent 1: non-finite probability
    traj[0, 2, 3, 5, 1] = np.inf  # agent 2: non-finite trajectory
    valid = np.array([True, True, True, False])  # agent 3: invalid
    pred = make_pred(probs, traj=traj, valid=valid)
    for spec in S.REGISTRY.values():
        if not spec.applicable(pred):
            continue
        v = spec.compute(pred)
        assert np.isfinite(v).all(), spec.name
        assert (v[1:] == spec.maximum(Z)).all(), spec.name
        assert v[0] < spec.maximum(Z), spec.name


def test_empty_prediction():
    pred = make_pred(np.zeros((5, 0, Z)))
    for spec in S.REGISTRY.values():
        if spec.applicable(pred):
            assert spec.compute(pred).shape == (0,)


def test_bad_true_maneuver():
    pred = make_pred(np.full((5, 2, Z), 0.25))
    with pytest.raises(DetectorError, match="true_maneuver"):
        S.ape_z(pred, np.array([0, 4]))
    with pytest.raises(DetectorError, match="true_maneuver"):
        S.ape_z(pred, np.array([0]))
