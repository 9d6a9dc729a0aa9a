import math

import numpy as np
import torch

from predictors.data.synthetic import make_windows
from predictors.grip.edl import annealing_factor, edl_loss, kl_to_uniform, make_edl_predictor
from predictors.grip.model import GripNet
from predictors.grip.train import TrainConfig, train
from tests.fakes.predictors import SMALL, scene_input


def test_annealing_factor():
    assert annealing_factor(0, 10) == 0.0
    assert annealing_factor(5, 10) == 0.5
    assert annealing_factor(25, 10) == 1.0
    assert annealing_factor(3, 0) == 1.0


def test_kl_to_uniform_is_zero_at_uniform_and_positive_elsewhere():
    assert abs(float(kl_to_uniform(torch.ones(4)))) < 1e-6
    assert float(kl_to_uniform(torch.tensor([5.0, 1.0, 1.0, 1.0]))) > 0
    # Closed form for Dir(a, 1, 1, 1) vs Dir(1):
    # log(Gamma(a+3) / (Gamma(4) Gamma(a))) + (a-1) (psi(a) - psi(a+3))
    a = 3.0
    expect = (
        math.lgamma(a + 3)
        - math.lgamma(4)
        - math.lgamma(a)
        + (a - 1)
        * (float(torch.digamma(torch.tensor(a))) - float(torch.digamma(torch.tensor(a + 3))))
    )
    assert abs(float(kl_to_uniform(torch.tensor([a, 1.0, 1.0, 1.0]))) - expect) < 1e-5


def test_edl_loss_rewards_evidence_for_the_true_class():
    label = torch.tensor([2])
    right = edl_loss(torch.tensor([[-5.0, -5.0, 6.0, -5.0]]), label, 10, 10)
    wrong = edl_loss(torch.tensor([[6.0, -5.0, -5.0, -5.0]]), label, 10, 10)
    assert float(right) < float(wrong)
    # KL term only on misleading evidence, switched off at epoch 0.
    no_kl = edl_loss(torch.tensor([[6.0, -5.0, -5.0, -5.0]]), label, 0, 10)
    assert float(no_kl) < float(wrong)


def test_edl_predictor_alpha_above_one_and_probs_normalised():
    pred = make_edl_predictor(GripNet(SMALL, members=1, seeds=[2]))
    out = pred.predict(scene_input(5))
    out.validate()
    assert out.alpha is not None and out.alpha.shape == (1, 5, 4)
    assert (out.alpha > 1.0).all()
    np.testing.assert_allclose(out.probs, out.alpha / out.alpha.sum(-1, keepdims=True), atol=1e-6)


def test_edl_model_trains():
    w = make_windows(episodes=4, scenes_per_episode=8, agents=(3, 7), seed=9)
    cfg = TrainConfig(members=1, edl=True, epochs=3, stage1_epochs=1, threads=1, arch=SMALL)
    net, metrics = train(w, cfg, progress=False)
    assert net.members == 1 and len(metrics["history"]) == 3
    assert metrics["history"][-1]["train_man"][0] < metrics["history"][1]["train_man"][0] + 0.5
