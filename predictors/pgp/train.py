"""Training of the PGP-style ensemble: behaviour cloning of the lane path plus a
winner-takes-all trajectory loss, all members in one stacked network.

Per member and batch (the members see the same batches; they differ by their initialisation
seed and their latent draws):

- ``L_bc``: the mean negative log-likelihood of the true lane path's decisions under the
  policy (:func:`predictors.pgp.features.true_paths`: the edges it takes, then "end");
- ``L_ade``: ``train_latents`` trajectories decoded from the *true* traversal with independent
  latent draws, the smallest ADE among them (the variety loss that lets ``z`` carry the
  longitudinal spread), averaged over the target agents. Off-graph agents (pedestrians) train
  the fallback decoder the same way with the off-map context.

The loss is ``L_bc + L_ade``; Adam. The scaffolding is the families' shared one
(:mod:`predictors.training`): the episode-wise validation split (``split_by_episode``) and
each member's parameters of its best validation epoch (``MemberBest``; training stops when
no member improved for ``patience`` epochs), and the gradient clipping, per member
(``clip_grad_per_member`` at ``grad_clip``): one member's large gradient never shrinks
another's step, so the members train as independent models on shared batches (:func:`step`).
The weights shipped before 12-17 evening were clipped jointly over all members
(``clip_grad_norm_`` at ``5 K``); the shipped ones since are the retrain with this rule
(``predictors/weights/MODEL_CARD.md``).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from predictors.base import PredictorError
from predictors.data.dataset import SceneWindows
from predictors.pgp.features import (
    GraphTables,
    build_batch,
    graph_tables,
    start_nodes,
    true_paths,
)
from predictors.pgp.lane_graph import LaneGraph
from predictors.pgp.model import PGPBatch, PGPConfig, PGPNet
from predictors.training import MemberBest, clip_grad_per_member, split_by_episode


@dataclass(frozen=True)
class TrainConfig:
    """Training hyperparameters (stored in the checkpoint's ``config.json``)."""

    members: int = 5
    epochs: int = 8
    batch_scenes: int = 16
    targets_per_batch: int = 128
    lr: float = 2e-3
    val_frac: float = 0.2
    max_scenes: int = 3000
    patience: int = 3
    seed: int = 0
    threads: int = 2
    grad_clip: float = 5.0
    arch: PGPConfig = field(default_factory=PGPConfig)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class _Batch:
    inputs: PGPBatch
    rows: torch.Tensor  # (M,) target rows of the batch
    future: torch.Tensor  # (M, TF, 2) agent-frame true future
    visited: torch.Tensor  # (M, V)
    node: torch.Tensor  # (M, L)
    action: torch.Tensor  # (M, L)
    mask: torch.Tensor  # (M, L)


def make_batch(
    w: SceneWindows,
    scenes: np.ndarray,
    tables: GraphTables,
    cfg: PGPConfig,
    max_targets: int | None = None,
    rng: np.random.Generator | None = None,
) -> _Batch:
    """The training batch of the real agents of ``scenes``: every agent is encoded (as a
    neighbour), the losses are taken on at most ``max_targets`` target agents drawn with
    ``rng`` (all targets when None)."""
    sub = w.subset(scenes)
    m = sub.agent_mask
    scene_of = np.broadcast_to(np.arange(len(scenes))[:, None], m.shape)[m]
    hist, valid, kind = sub.hist[m], sub.valid[m], sub.kind[m].astype(np.int64)
    target = sub.target[m] & np.isfinite(sub.future[m]).all(axis=(1, 2))
    start = start_nodes(tables, hist, kind)
    inputs = build_batch(tables, cfg, hist, valid, kind, scene=scene_of, start=start)
    rows = np.flatnonzero(target)
    if max_targets is not None and len(rows) > max_targets:
        rows = np.sort((rng or np.random.default_rng(0)).choice(rows, max_targets, replace=False))
    fut = sub.future[m][rows].astype(np.float64)
    paths = true_paths(tables, cfg, hist[rows], fut, start[rows])
    now = hist[rows, -1].astype(np.float64)
    c, s = np.cos(now[:, 2])[:, None], np.sin(now[:, 2])[:, None]
    dx, dy = fut[..., 0] - now[:, None, 0], fut[..., 1] - now[:, None, 1]
    local = np.stack([dx * c + dy * s, -dx * s + dy * c], axis=-1)
    return _Batch(
        inputs,
        torch.from_numpy(rows),
        torch.from_numpy(local.astype(np.float32)),
        torch.from_numpy(paths.visited),
        torch.from_numpy(paths.node),
        torch.from_numpy(paths.action),
        torch.from_numpy(paths.mask),
    )


def losses(
    net: PGPNet, tables: GraphTables, b: _Batch, gen: torch.Generator | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-member ``(L_bc (K,), L_ade (K,))`` of one batch."""
    codes = net.encode_nodes(tables.node_feats)
    enc = net.encode(b.inputs, codes, b.rows)
    k, m = enc.h_a.shape[:2]
    lp = enc.log_pi  # (K, M, V, E + 1)
    e1 = lp.shape[-1]
    at_node = torch.gather(lp, 2, b.node[None, :, :, None].expand(k, -1, -1, e1))
    chosen = torch.gather(at_node, 3, b.action[None, :, :, None].expand(k, -1, -1, 1))
    chosen = chosen.squeeze(-1).masked_fill(~b.mask[None], 0.0)
    l_bc = -chosen.sum(dim=(1, 2)) / b.mask.sum().clamp(min=1)
    draws = net.cfg.train_latents
    visited = b.visited[None, :, None].expand(k, -1, draws, -1)
    z = torch.randn(k, m, draws, net.cfg.latent, generator=gen)
    traj = net.decode(enc, visited, z)  # (K, M, draws, TF, 2)
    ade = torch.linalg.vector_norm(traj - b.future[None, :, None], dim=-1).mean(-1)
    l_ade = ade.min(dim=2).values.mean(dim=1)
    return l_bc, l_ade


def step(
    net: PGPNet,
    opt: torch.optim.Optimizer,
    tables: GraphTables,
    b: _Batch,
    grad_clip: float,
) -> torch.Tensor:
    """One optimiser step on batch ``b``: the summed members' losses backpropagated, each
    member's gradient clipped to norm ``grad_clip`` on its own (``clip_grad_per_member``),
    then ``opt``'s update. Returns the per-member losses ``(K,)`` (detached)."""
    l_bc, l_ade = losses(net, tables, b)
    opt.zero_grad()
    (l_bc + l_ade).sum().backward()
    clip_grad_per_member(net, grad_clip)
    opt.step()
    return (l_bc + l_ade).detach()


def train(
    windows: SceneWindows, graph: LaneGraph, cfg: TrainConfig, progress: bool = True
) -> tuple[PGPNet, dict]:
    """Train ``cfg.members`` members on ``windows`` (on the network of ``graph``).

    Returns:
        The network (each member at its best validation epoch) and metrics: per-member best
        validation ``bc`` / ``ade`` losses and ``best_epoch`` (1-based; -1: never improved,
        the member keeps its initialisation), epochs run, seconds, sample counts, history.

    Raises:
        PredictorError: no scenes, or a validation split the episodes cannot give.
    """
    if windows.num_scenes == 0:
        raise PredictorError("no scene windows to train on")
    old_threads = torch.get_num_threads()
    torch.set_num_threads(cfg.threads)
    try:
        return _train(windows, graph, cfg, progress)
    finally:
        torch.set_num_threads(old_threads)


def _train(
    windows: SceneWindows, graph: LaneGraph, cfg: TrainConfig, progress: bool
) -> tuple[PGPNet, dict]:
    t0 = time.perf_counter()
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    tables = graph_tables(graph, cfg.arch)
    tr, va = split_by_episode(windows, cfg.val_frac, cfg.seed)
    if len(tr) > cfg.max_scenes:
        tr = np.sort(rng.choice(tr, cfg.max_scenes, replace=False))
    max_val = max(cfg.max_scenes // 5, 1)
    if len(va) > max_val:
        va = np.sort(rng.choice(va, max_val, replace=False))
    bs = cfg.batch_scenes

    def batches(idx: np.ndarray) -> list[_Batch]:
        return [
            make_batch(windows, idx[i : i + bs], tables, cfg.arch, cfg.targets_per_batch, rng)
            for i in range(0, len(idx), bs)
        ]

    train_b = batches(rng.permutation(tr))
    val_b = batches(va)
    n_train = sum(len(b.rows) for b in train_b)
    n_val = sum(len(b.rows) for b in val_b)
    on_graph = sum(int(b.inputs.on_graph[b.rows].sum()) for b in train_b)
    if progress:
        print(
            f"pgp: {n_train} training / {n_val} validation targets, {on_graph} on the lane "
            f"graph; batches prepared in {time.perf_counter() - t0:.0f} s",
            flush=True,
        )
    net = PGPNet(cfg.arch, cfg.members, seeds=[cfg.seed * 1000 + k for k in range(cfg.members)])
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    k = cfg.members
    best = MemberBest(net)
    best_parts = [(float("nan"), float("nan"))] * k
    since = torch.zeros(k, dtype=torch.long)  # epochs since each member's best
    history = []
    epochs_run = 0
    for epoch in range(cfg.epochs):
        net.train()
        tot = torch.zeros(k)
        for j in rng.permutation(len(train_b)):
            tot += step(net, opt, tables, train_b[j], cfg.grad_clip)
        net.eval()
        vb, vd = torch.zeros(k), torch.zeros(k)
        gen = torch.Generator().manual_seed(cfg.seed + 1)  # the same latents every epoch
        with torch.no_grad():
            for b in val_b or train_b[:4]:
                l_bc, l_ade = losses(net, tables, b, gen)
                vb += l_bc * len(b.rows)
                vd += l_ade * len(b.rows)
        count = max(n_val if val_b else sum(len(b.rows) for b in train_b[:4]), 1)
        vb, vd = vb / count, vd / count
        val = vb + vd
        epochs_run = epoch + 1
        best.update(net, val.tolist(), epochs_run)
        improved = torch.tensor([e == epochs_run for e in best.epoch])
        for m in torch.nonzero(improved).flatten().tolist():
            best_parts[m] = (float(vb[m]), float(vd[m]))
        since = torch.where(improved, 0, since + 1)
        history.append(
            {
                "epoch": epoch,
                "train": (tot / len(train_b)).tolist(),
                "val_bc": vb.tolist(),
                "val_ade": vd.tolist(),
            }
        )
        if progress:
            print(
                f"epoch {epoch}: train {(tot / len(train_b)).mean():.3f} | val bc "
                + " ".join(f"{x:.3f}" for x in vb.tolist())
                + " | val minADE_8 "
                + " ".join(f"{x:.3f}" for x in vd.tolist())
                + f" | {time.perf_counter() - t0:.0f} s",
                flush=True,
            )
        if bool((since >= cfg.patience).all()):
            break
    best.restore(net)
    metrics = {
        "val_bc": [p[0] for p in best_parts],
        "val_min_ade_8_m": [p[1] for p in best_parts],
        "best_epoch": best.epoch,
        "epochs_run": epochs_run,
        "train_seconds": time.perf_counter() - t0,
        "train_targets": n_train,
        "val_targets": n_val,
        "train_targets_on_graph": on_graph,
        "history": history,
    }
    return net.eval(), metrics
