"""The Trajectron++-style model's pieces on small known cases: KL, ELBO, mutual information,
dynamics, linearised covariance, the folded decoder, member independence."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from predictors.base import FRAME_DT_S, TF
from predictors.trajectron.features import FE, NODE_IN, NUM_CLASSES
from predictors.trajectron.model import (
    A_SCALE_MPS2,
    LOG_P_MAX,
    POS_FLOOR_M2,
    V_SCALE_MPS,
    W_SCALE_RADPS,
    TrajectronConfig,
    TrajectronNet,
    batch_mutual_information,
    categorical_kl,
    elbo_terms,
    gaussian_log_prob,
    integrate,
    kl_weight,
)

TINY = TrajectronConfig(
    hist_hidden=8, edge_hidden=4, attention_hidden=4, future_hidden=4, latent=5,
    latent_hidden=8, decoder_hidden=6,
)  # fmt: skip
DT = FRAME_DT_S


def test_kl_of_identical_categoricals_is_zero():
    logits = torch.randn(3, 7, 25)
    assert torch.allclose(categorical_kl(logits, logits), torch.zeros(3, 7), atol=1e-6)


def test_kl_two_values_by_hand():
    q = torch.log(torch.tensor([0.5, 0.5]))
    p = torch.log(torch.tensor([0.25, 0.75]))
    want = 0.5 * math.log(0.5 / 0.25) + 0.5 * math.log(0.5 / 0.75)
    assert float(categorical_kl(q, p)) == pytest.approx(want, abs=1e-6)
    assert float(categorical_kl(p, q)) == pytest.approx(
        0.25 * math.log(0.5) + 0.75 * math.log(1.5), abs=1e-6
    )


def test_mutual_information_of_the_prior_over_a_batch():
    same = torch.log(torch.tensor([[[0.2, 0.8], [0.2, 0.8]]]))
    assert float(batch_mutual_information(same, torch.ones(1, 2))) == pytest.approx(0, abs=1e-6)
    onehot = torch.tensor([[[30.0, -30.0], [-30.0, 30.0]]])
    assert float(batch_mutual_information(onehot, torch.ones(1, 2))) == pytest.approx(
        math.log(2), abs=1e-5
    )
    # a padding row (weight 0) does not count
    three = torch.cat((onehot, torch.tensor([[[30.0, -30.0]]])), 1)
    mi = batch_mutual_information(three, torch.tensor([[1.0, 1.0, 0.0]]))
    assert float(mi) == pytest.approx(math.log(2), abs=1e-5)


def test_gaussian_log_prob_matches_scipy_like_formula():
    cov = torch.tensor([[2.0, 0.3], [0.3, 0.5]])
    y, m = torch.tensor([1.0, -0.5]), torch.tensor([0.2, 0.1])
    d = (y - m).numpy()
    c = cov.numpy()
    want = -math.log(2 * math.pi) - 0.5 * math.log(np.linalg.det(c))
    want -= 0.5 * d @ np.linalg.solve(c, d)
    assert float(gaussian_log_prob(y, m, cov)) == pytest.approx(want, abs=1e-5)


def test_elbo_terms_on_a_known_case():
    """Two latent values; q puts all its mass on value 0, whose Gaussians sit on the truth
    with variance s2: LL = TF (-log 2 pi - log s2) exactly; the KL floor binds from below."""
    s2 = 0.04
    fut = torch.zeros(1, 1, TF, 2)
    mean = torch.zeros(1, 1, 2, TF, 2)
    mean[:, :, 1] = 5.0  # the other value is far away: no mass from it either
    cov = torch.eye(2).expand(1, 1, 2, TF, 2, 2) * s2
    logits_q = torch.tensor([[[40.0, -40.0]]])
    logits_p = torch.log(torch.tensor([[[0.5, 0.5]]]))
    terms = elbo_terms(mean, cov, fut, logits_q, logits_p, torch.ones(1, 1), kl_min=1.0)
    per_step = -math.log(2 * math.pi) - math.log(s2)
    assert per_step < LOG_P_MAX
    assert float(terms.log_likelihood) == pytest.approx(TF * per_step, rel=1e-5)
    assert float(terms.kl) == pytest.approx(math.log(2), abs=1e-5)
    assert float(terms.kl_floored) == pytest.approx(1.0)  # the floor (free bits)
    assert float(terms.mutual_info_p) == pytest.approx(0.0, abs=1e-6)
    want = TF * per_step - 0.5 * 1.0 + 0.0
    assert float(terms.elbo(0.5)) == pytest.approx(want, rel=1e-5)


def test_elbo_clips_each_step_and_mixes_by_q():
    fut = torch.zeros(1, 1, TF, 2)
    mean = torch.zeros(1, 1, 2, TF, 2)
    tight = torch.eye(2).expand(1, 1, 2, TF, 2, 2) * 1e-4  # log N = 7.4 > LOG_P_MAX
    logits = torch.zeros(1, 1, 2)
    terms = elbo_terms(mean, tight, fut, logits, logits, torch.ones(1, 1), kl_min=0.0)
    assert float(terms.log_likelihood) == pytest.approx(TF * LOG_P_MAX)
    # q = (0.25, 0.75) over two values with different variances: logsumexp of the mixture
    cov = torch.stack((torch.eye(2) * 1.0, torch.eye(2) * 4.0))[None, None, :, None]
    cov = cov.expand(1, 1, 2, TF, 2, 2)
    lq = torch.log(torch.tensor([[[0.25, 0.75]]]))
    terms = elbo_terms(mean, cov, fut, lq, lq, torch.ones(1, 1), kl_min=0.0)
    mix = 0.25 / (2 * math.pi) + 0.75 / (2 * math.pi * 4.0)
    assert float(terms.log_likelihood) == pytest.approx(TF * math.log(mix), rel=1e-5)


def test_kl_weight_anneals_from_start_to_finish():
    assert kl_weight(0, 400, 4, 0.0, 1.0) < 0.02
    assert kl_weight(400, 400, 4, 0.0, 1.0) == pytest.approx(0.5)
    assert kl_weight(4000, 400, 4, 0.0, 1.0) == pytest.approx(1.0)


def _ctrl(mu: np.ndarray, log_sigma: float = -20.0) -> torch.Tensor:
    """``(1, 1, 1, TF, 5)`` decoder output with control means ``mu (TF, 2)``."""
    out = np.zeros((1, 1, 1, TF, 5), np.float32)
    out[..., :2] = mu
    out[..., 2:4] = log_sigma
    return torch.from_numpy(out)


def test_unicycle_constant_acceleration_and_straight_line():
    v0, acc = 4.0, 1.0
    mu = np.tile([0.0, acc / A_SCALE_MPS2], (TF, 1))
    mean, _ = integrate(_ctrl(mu), torch.tensor([[v0]]), torch.tensor([[True]]), False)
    t = np.arange(1, TF + 1) * DT
    np.testing.assert_allclose(mean[0, 0, 0, :, 0].numpy(), v0 * t + 0.5 * acc * t**2, atol=1e-5)
    np.testing.assert_allclose(mean[0, 0, 0, :, 1].numpy(), 0.0, atol=1e-6)


def test_unicycle_constant_turn_rate_midpoint_chords():
    v0, w = 5.0, 0.4
    mu = np.tile([w / W_SCALE_RADPS, 0.0], (TF, 1))
    mean, _ = integrate(_ctrl(mu), torch.tensor([[v0]]), torch.tensor([[True]]), False)
    p, phi, want = np.zeros(2), 0.0, []
    for _ in range(TF):  # midpoint rule: the chord along the mid-step heading
        p = p + v0 * DT * np.array([math.cos(phi + w * DT / 2), math.sin(phi + w * DT / 2)])
        phi += w * DT
        want.append(p)
    np.testing.assert_allclose(mean[0, 0, 0].numpy(), np.array(want), atol=1e-5)
    # every point lies on the circle of radius v dt / (2 sin(w dt / 2)) through the origin
    r = v0 * DT / (2 * math.sin(w * DT / 2))
    centre = np.array([0.0, r])
    np.testing.assert_allclose(np.linalg.norm(np.array(want) - centre, axis=1), r, rtol=1e-5)


def test_single_integrator_velocity_control():
    v0 = 1.2
    mu = np.tile([0.5, -0.25], (TF, 1))  # velocity (v0 + 1, -0.5) m/s
    mean, cov = integrate(_ctrl(mu, 0.0), torch.tensor([[v0]]), torch.tensor([[False]]), True)
    t = np.arange(1, TF + 1) * DT
    np.testing.assert_allclose(mean[0, 0, 0, :, 0].numpy(), (v0 + 0.5 * V_SCALE_MPS) * t, atol=1e-5)
    np.testing.assert_allclose(mean[0, 0, 0, :, 1].numpy(), -0.25 * V_SCALE_MPS * t, atol=1e-5)
    # unit log-sigma: velocity variance V_SCALE^2 per step, position variance adds dt^2 of it
    want = V_SCALE_MPS**2 * DT**2 * np.arange(1, TF + 1) + POS_FLOOR_M2
    np.testing.assert_allclose(cov[0, 0, 0, :, 0, 0].numpy(), want, rtol=1e-5)
    np.testing.assert_allclose(cov[0, 0, 0, :, 0, 1].numpy(), 0.0, atol=1e-6)


def test_unicycle_covariance_equals_the_4x4_propagation():
    rng = np.random.default_rng(0)
    ctrl = torch.from_numpy(rng.normal(0, 0.7, (2, 3, 4, TF, 5)).astype(np.float32))
    speed = torch.from_numpy(rng.uniform(0, 10, (2, 3)).astype(np.float32))
    uni = torch.ones(2, 3, dtype=torch.bool)
    _, cov = integrate(ctrl, speed, uni, True)
    c = ctrl.double().numpy()
    for k, r, s in [(0, 0, 0), (1, 2, 3), (0, 1, 2)]:
        w = W_SCALE_RADPS * c[k, r, s, :, 0]
        a = A_SCALE_MPS2 * c[k, r, s, :, 1]
        sig = np.exp(np.clip(c[k, r, s, :, 2:4], -6, 3)) * [W_SCALE_RADPS, A_SCALE_MPS2]
        rho = np.tanh(c[k, r, s, :, 4]) * 0.999
        phi, v, p = 0.0, float(speed[k, r]), np.zeros((4, 4))
        for t in range(TF):
            phim, vm = phi + 0.5 * w[t] * DT, v + 0.5 * a[t] * DT
            f = np.eye(4)
            f[0, 2], f[0, 3] = -DT * vm * math.sin(phim), DT * math.cos(phim)
            f[1, 2], f[1, 3] = DT * vm * math.cos(phim), DT * math.sin(phim)
            g = np.zeros((4, 2))
            g[:2] = f[:2, 2:] * DT / 2
            g[2, 0] = g[3, 1] = DT
            su = np.array([[sig[t, 0] ** 2, rho[t] * sig[t, 0] * sig[t, 1]], [0, sig[t, 1] ** 2]])
            su[1, 0] = su[0, 1]
            p = f @ p @ f.T + g @ su @ g.T
            np.testing.assert_allclose(
                cov[k, r, s, t].numpy(), p[:2, :2] + POS_FLOOR_M2 * np.eye(2), rtol=2e-4, atol=1e-6
            )
            phi, v = phi + w[t] * DT, v + a[t] * DT


def _inputs(k: int, rows: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    node = torch.randn(k, rows, 6, NODE_IN, generator=g)
    agg = torch.randn(k, rows, 6, NUM_CLASSES, FE, generator=g)
    present = torch.rand(k, rows, NUM_CLASSES, generator=g) > 0.3
    cls = torch.randint(0, NUM_CLASSES, (k, rows), generator=g)
    return node, agg, present, cls


def test_folded_decoder_equals_the_plain_gru_with_fed_back_controls():
    net = TrajectronNet(TINY, 2, seeds=[3, 4])
    with torch.no_grad():
        for t in net.parameters():
            t.add_(torch.randn(t.shape, generator=torch.Generator().manual_seed(9)) * 0.3)
    node, agg, present, cls = _inputs(1, 4)
    x = net.encode(node, agg, present, cls)
    z = torch.randint(0, TINY.latent, (2, 4, 3), generator=torch.Generator().manual_seed(1))
    got = net.decode(x, node[:, :, -1], z)
    st = {n: t.detach() for n, t in net.state().items()}
    hd = TINY.decoder_hidden
    for k in range(2):
        for r in range(4):
            for s in range(3):
                onehot = torch.nn.functional.one_hot(z[k, r, s], TINY.latent).float()
                zx = torch.cat((onehot, x[k, r]))
                w_zx = torch.cat((st["dec.w_z"][k], st["dec.w_x"][k]))
                h = torch.tanh(zx @ torch.cat((st["dec.h0.wz"][k], st["dec.h0.wx"][k])) +
                               st["dec.h0.b"][k])  # fmt: skip
                a = node[0, r, -1] @ st["dec.a0.w"][k] + st["dec.a0.b"][k]
                for t in range(TF):
                    gx = zx @ w_zx + a @ st["dec.w_a"][k] + st["dec.b_ih"][k]
                    gh = h @ st["dec.w_hh"][k] + st["dec.b_hh"][k]
                    rr = torch.sigmoid(gx[:hd] + gh[:hd])
                    u = torch.sigmoid(gx[hd : 2 * hd] + gh[hd : 2 * hd])
                    n = torch.tanh(gx[2 * hd :] + rr * gh[2 * hd :])
                    h = (1 - u) * n + u * h
                    out = h @ st["dec.out.w"][k] + st["dec.out.b"][k]
                    torch.testing.assert_close(got[k, r, s, t], out, atol=1e-5, rtol=1e-4)
                    a = out[:2]


def test_members_do_not_mix():
    net = TrajectronNet(TINY, 3, seeds=[0, 1, 2])
    node, agg, present, cls = _inputs(1, 5)
    x = net.encode(node, agg, present, cls)
    ctrl = net.decode(x, node[:, :, -1], None)
    for k in range(3):
        m = net.member(k)
        xk = m.encode(node, agg, present, cls)
        torch.testing.assert_close(xk[0], x[k], atol=1e-6, rtol=1e-5)
        torch.testing.assert_close(m.decode(xk, node[:, :, -1], None)[0], ctrl[k], atol=1e-5,
                                   rtol=1e-4)  # fmt: skip
    # distinct seeds give distinct members
    assert not torch.allclose(x[0], x[1])


def test_absent_edge_types_do_not_change_the_condition():
    net = TrajectronNet(TINY, 1)
    node, agg, present, cls = _inputs(1, 3)
    present = torch.zeros_like(present)
    x1 = net.encode(node, agg, present, cls)
    x2 = net.encode(node, agg * 7.0, present, cls)
    torch.testing.assert_close(x1, x2)
    assert torch.all(x1[..., TINY.hist_hidden :] == 0)
