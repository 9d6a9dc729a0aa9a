from dataclasses import replace

import numpy as np
import pytest
import torch

from predictors.base import PredictorError
from predictors.grip.model import GripNet
from predictors.grip.train import TrainConfig, _Data, _losses, train
from tests.fakes.predictors import SMALL


def test_a_few_steps_reduce_both_losses(windows):
    data = _Data(windows)
    net = GripNet(SMALL, members=2, seeds=[0, 1])
    opt = torch.optim.Adam(net.parameters(), lr=5e-3)
    idx = np.concatenate([np.arange(16), np.arange(16, 32)])
    b, label, ok, fut = data.batch(idx, members=2)
    cfg = TrainConfig(members=2, arch=SMALL)
    first = None
    for _ in range(40):
        reg, man, _, _ = _losses(net, b, label, ok, fut, False, 0, cfg)
        if first is None:
            first = (reg.detach().clone(), man.detach().clone())
        opt.zero_grad()
        (reg + man).sum().backward()
        opt.step()
    assert torch.all(reg < 0.7 * first[0]), (reg, first[0])
    assert torch.all(man < 0.9 * first[1]), (man, first[1])


def test_training_is_deterministic_and_restores_the_best_epoch(windows):
    cfg = TrainConfig(members=2, epochs=2, stage1_epochs=1, seed=4, threads=1, arch=SMALL)
    a, ma = train(windows, cfg, progress=False)
    b, mb = train(windows, cfg, progress=False)
    for name, t in a.state().items():
        torch.testing.assert_close(t, b.state()[name], atol=0, rtol=0)
    assert ma["best_epoch"] == [2, 2] and ma["val"]["samples"] > 0
    assert ma["history"][0]["stage"] == 1 and ma["history"][1]["stage"] == 2
    # Members differ (own init seed and shuffling).
    assert not torch.allclose(a.p("g.w")[0], a.p("g.w")[1])


def test_trained_ensemble_beats_its_start(trained):
    _, metrics = trained
    hist = metrics["history"]
    assert all(v < u for v, u in zip(hist[-1]["val"]["ade"], hist[0]["val"]["ade"], strict=True))


def test_edl_training_needs_one_member(windows):
    with pytest.raises(PredictorError, match="one member"):
        train(windows, TrainConfig(members=3, edl=True, arch=SMALL), progress=False)


def test_fine_tuning_starts_from_the_given_network_and_keeps_it_unless_beaten(windows, trained):
    start, _ = trained  # K = 3, SMALL
    cfg = TrainConfig(
        members=3, epochs=1, stage1_epochs=0, seed=2, threads=1, arch=SMALL, init_from="t"
    )
    # epoch 0 is the starting network's validation; with lr 0 no epoch beats it
    frozen, m = train(windows, replace(cfg, lr=0.0), False, init=start)
    assert m["history"][0]["epoch"] == 0 and m["epochs_run"] == 1
    assert m["best_epoch"] == [0, 0, 0]
    for name, t in start.state().items():
        torch.testing.assert_close(frozen.state()[name], t, atol=0, rtol=0)
    # with a learning rate it trains on from there: epoch 1 starts at the init's loss level
    tuned, m = train(windows, cfg, False, init=start)
    fresh, f = train(windows, replace(cfg, init_from=""), False)
    assert np.mean(m["history"][1]["val"]["ade"]) < np.mean(f["history"][0]["val"]["ade"])
    assert not torch.equal(tuned.p("g.w"), start.p("g.w"))  # start's tensors not modified
    torch.testing.assert_close(start.state()["g.w"], trained[0].state()["g.w"])


def test_fine_tuning_refuses_another_architecture(windows, trained):
    start, _ = trained
    with pytest.raises(PredictorError, match="cannot fine-tune"):
        train(windows, TrainConfig(members=2, epochs=1, arch=SMALL), False, init=start)
