"""Training on a tiny synthetic data set of cars driving along the tiny network's lanes: the
losses fall, each member keeps its best epoch, the early stop."""

from __future__ import annotations

import numpy as np
import torch

from predictors.base import TF, TH
from predictors.data.dataset import SceneWindows
from predictors.pgp.model import PGPConfig
from predictors.pgp.train import TrainConfig, train


def lane_windows(graph, scenes: int = 12, agents: int = 4, seed: int = 0) -> SceneWindows:
    rng = np.random.default_rng(seed)
    lanes = [graph.lane_ids.index(x) for x in ("WC_1", "WC_2")]
    hist = np.zeros((scenes, agents, TH, 4), np.float32)
    fut = np.zeros((scenes, agents, TF, 2), np.float32)
    for s in range(scenes):
        for a in range(agents):
            y = float(graph.poses[lanes[a % 2], 0, 1])
            v = rng.uniform(2.0, 10.0)
            x0 = rng.uniform(-55.0, -40.0)
            t = np.arange(TH + TF) * 0.5
            x = x0 + v * t
            hist[s, a, :, 0], hist[s, a, :, 1], hist[s, a, :, 3] = x[:TH], y, v
            fut[s, a, :, 0], fut[s, a, :, 1] = x[TH:], y
    shape = (scenes, agents)
    return SceneWindows(
        hist=hist,
        valid=np.ones((*shape, TH), bool),
        kind=np.zeros(shape, np.int8),
        ids=np.tile(np.arange(agents), (scenes, 1)),
        agent_mask=np.ones(shape, bool),
        future=fut,
        future_valid=np.ones((*shape, TF), bool),
        label=np.zeros(shape, np.int8),
        route_maneuver=np.zeros(shape, np.int8),
        target=np.ones(shape, bool),
        episode=np.arange(scenes, dtype=np.int32) % 3,
        t_s=np.zeros(scenes, np.float32),
    )


def test_training_lowers_the_losses(tiny_graph):
    w = lane_windows(tiny_graph)
    arch = PGPConfig(hidden=16, decoder_hidden=16, max_nodes=12, max_hops=3, train_latents=4)
    cfg = TrainConfig(
        members=2,
        epochs=4,
        batch_scenes=4,
        lr=5e-3,
        seed=0,
        threads=1,
        max_scenes=12,
        patience=4,
        arch=arch,
    )
    net, metrics = train(w, tiny_graph, cfg, progress=False)
    hist = metrics["history"]
    assert net.members == 2 and metrics["epochs_run"] == 4
    assert metrics["train_targets_on_graph"] == metrics["train_targets"]
    first, last = np.array(hist[0]["train"]), np.array(hist[-1]["train"])
    assert (last < first).all()
    assert all(np.isfinite(metrics["val_min_ade_8_m"]))


def _tiny(epochs: int, lr: float, seed: int, patience: int) -> TrainConfig:
    arch = PGPConfig(hidden=16, decoder_hidden=16, max_nodes=12, max_hops=3, train_latents=4)
    return TrainConfig(
        members=2,
        epochs=epochs,
        batch_scenes=4,
        lr=lr,
        seed=seed,
        threads=1,
        max_scenes=12,
        patience=patience,
        arch=arch,
    )


def _val(metrics: dict) -> np.ndarray:
    """``(epochs, K)`` validation losses of the history."""
    return np.array([np.add(h["val_bc"], h["val_ade"]) for h in metrics["history"]])


def test_each_member_keeps_its_best_epoch(tiny_graph):
    """MemberBest: a member whose best epoch is not the last comes back with the parameters
    of that epoch, the same as a run that stops there (training is seeded and a shorter
    run is the prefix of a longer one)."""
    w = lane_windows(tiny_graph)
    full_net, full = train(w, tiny_graph, _tiny(6, 5e-2, 0, 6), progress=False)
    val = _val(full)
    assert full["best_epoch"] == (val.argmin(axis=0) + 1).tolist()
    at_best = [full["history"][e - 1]["val_bc"][m] for m, e in enumerate(full["best_epoch"])]
    assert full["val_bc"] == at_best
    early = [m for m, e in enumerate(full["best_epoch"]) if e < full["epochs_run"]]
    assert early, "the case must have a member whose best epoch is not the last"
    m = early[0]
    short_net, _ = train(w, tiny_graph, _tiny(full["best_epoch"][m], 5e-2, 0, 6), progress=False)
    a, b = full_net.member(m).state(), short_net.member(m).state()
    assert all(torch.equal(a[n], b[n]) for n in a)


def test_training_stops_when_no_member_improved_for_patience_epochs(tiny_graph):
    w = lane_windows(tiny_graph)
    _, metrics = train(w, tiny_graph, _tiny(10, 2e-1, 2, 1), progress=False)
    last_best = max(max(e, 0) for e in metrics["best_epoch"])
    assert metrics["epochs_run"] < 10
    assert metrics["epochs_run"] - last_best == 1  # patience 1: one stale epoch for all
    assert (_val(metrics)[-1] >= _val(metrics).min(axis=0)).all()


def test_one_members_huge_gradient_leaves_the_others_step_alone(tiny_graph):
    """Per-member clipping: member 1 made to have a huge loss (its output layer scaled by
    1e6) changes nothing of member 0's gradient or Adam step; clipped jointly, member 0's
    gradient would shrink by about 1e6 and its first Adam step with it (the step is
    ``g / (|g| + eps)``, so a gradient near ``eps`` moves less)."""
    from predictors.pgp.features import graph_tables
    from predictors.pgp.model import PGPNet
    from predictors.pgp.train import make_batch, step

    w = lane_windows(tiny_graph, scenes=4)
    cfg = _tiny(1, 1e-2, 0, 1)
    tables = graph_tables(tiny_graph, cfg.arch)
    batch = make_batch(w, np.arange(4), tables, cfg.arch)
    runs = {}
    for huge in (False, True):
        torch.manual_seed(0)
        net = PGPNet(cfg.arch, 2, seeds=[0, 1])
        if huge:
            with torch.no_grad():
                net.p("dec.out")[1].mul_(1e6)
        before = {n: t.clone() for n, t in net.state().items()}
        opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
        loss = step(net, opt, tables, batch, grad_clip=cfg.grad_clip)
        grads = {n: net.p(n).grad[0].clone() for n in net.names}
        moved = {n: net.state()[n][0] - before[n][0] for n in net.names}
        runs[huge] = loss, grads, moved
    (loss_a, grad_a, moved_a), (loss_b, grad_b, moved_b) = runs[False], runs[True]
    assert loss_b[1] > 1e4 * loss_a[1] and loss_b[0] == loss_a[0]
    for n in grad_a:
        torch.testing.assert_close(grad_b[n], grad_a[n], rtol=0, atol=0)
        torch.testing.assert_close(moved_b[n], moved_a[n], rtol=0, atol=0)
    assert sum(float(g.pow(2).sum()) for g in grad_a.values()) ** 0.5 <= cfg.grad_clip * 1.0001
