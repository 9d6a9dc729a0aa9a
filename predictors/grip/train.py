"""Two-stage training of GRIP+++ ensembles and of the EDL model (paper section IV-A).

Stage 1 (``stage1_epochs``): regression loss under the true maneuver only (eq. 10, the mean
over the ``TF`` steps of the L2 displacement). Stage 2: ``L_reg + lambda * L_man`` (eq. 11)
with ``L_man`` the cross-entropy, or the EDL loss (``edl.py``) for the evidential model.
Losses are averaged over ``target`` agents only; the other agents are graph context.

All ``K`` members train together in one stacked network, but independently: member ``k`` has
its own initialisation seed and its own shuffling generator, so it sees its own batches; the
per-member losses are summed (their gradients do not mix: Adam and the per-member gradient
clipping act element/member-wise). Early stopping restores each member's best epoch (stage 2,
validation ``L_reg + lambda * NLL``); training stops when no member improved for ``patience``
epochs. The validation split is by episode. Seeded and deterministic.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from tqdm import tqdm

from predictors.base import TF, PredictorError, Z
from predictors.data.dataset import SceneWindows
from predictors.grip.edl import edl_loss
from predictors.grip.features import build_batch, split_members, to_local
from predictors.grip.model import GripConfig, GripNet
from predictors.training import MemberBest, clip_grad_per_member, split_by_episode


@dataclass(frozen=True)
class TrainConfig:
    """Training hyperparameters (recorded in the checkpoint)."""

    members: int = 5
    edl: bool = False
    epochs: int = 30
    stage1_epochs: int = -1  # -1: a third of the epochs
    lambda_man: float = 1.0
    val_frac: float = 0.2
    seed: int = 0
    batch_scenes: int = 32
    lr: float = 3e-3
    grad_clip: float = 5.0
    patience: int = 6
    annealing_epochs: int = 10
    threads: int = 2
    arch: GripConfig = field(default_factory=GripConfig)
    init_from: str = ""  # a checkpoint the members start from (fine-tuning); "" = random init
    init_weights_sha256: str = ""  # that checkpoint's weights.safetensors

    @property
    def stage1(self) -> int:
        return self.epochs // 3 if self.stage1_epochs < 0 else min(self.stage1_epochs, self.epochs)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["stage1_epochs"] = self.stage1
        return d


def compact_agents(w: SceneWindows) -> SceneWindows:
    """Reorder agents so that the real ones come first in every scene (padding last)."""
    order = np.argsort(~w.agent_mask, axis=1, kind="stable")
    out = {}
    for name in w.__dataclass_fields__:
        a = getattr(w, name)
        if a.ndim >= 2:
            idx = order.reshape(*order.shape, *([1] * (a.ndim - 2)))
            a = np.take_along_axis(a, idx, axis=1)
        out[name] = a
    return SceneWindows(**out)


class _Data:
    """Windows with real agents first and only scenes that hold a training target."""

    def __init__(self, w: SceneWindows) -> None:
        w = compact_agents(w)
        keep = w.target.any(1)
        self.w = w.subset(keep)
        self.n_real = self.w.agent_mask.sum(1)
        self.samples = int(self.w.target.sum())

    def __len__(self) -> int:
        return self.w.num_scenes

    def batch(self, idx: np.ndarray, members: int | None = None):
        """Model input and targets for scenes ``idx`` (member-major if ``members``)."""
        n = max(int(self.n_real[idx].max()), 1)
        w = self.w
        b = build_batch(w.hist[idx, :n], w.valid[idx, :n], w.kind[idx, :n], w.agent_mask[idx, :n])
        label = torch.from_numpy(w.label[idx, :n].astype(np.int64))
        fut = torch.from_numpy(w.future[idx, :n])
        ok = (
            torch.from_numpy(w.target[idx, :n])
            & b.agent_ok
            & (label >= 0)
            & (label < Z)
            & torch.isfinite(fut).flatten(2).all(-1)
        )
        fut_local = to_local(torch.nan_to_num(fut), b.origin, b.heading)
        label = label.clamp(0, Z - 1)
        if members is not None:
            b = split_members(b, members)
            label, ok = label.view(members, -1, n), ok.view(members, -1, n)
            fut_local = fut_local.view(members, -1, n, TF, 2)
        return b, label, ok, fut_local


def _losses(net, batch, label, ok, fut, edl: bool, kl_epoch: int, cfg: TrainConfig):
    """Per-member regression and maneuver losses ``(K,)``, plus logits and trajectories."""
    z = label if label.dim() == 3 else label[None]
    logits, traj = net(batch, z=z)
    okf = ok.to(torch.float32)
    if okf.dim() == 2:
        okf, fut = okf[None], fut[None]
    denom = okf.sum((1, 2)).clamp_min(1.0)
    reg = torch.linalg.vector_norm(traj[:, :, :, 0] - fut, dim=-1).mean(-1)  # (K, B, N)
    reg = (reg * okf).sum((1, 2)) / denom
    lab = z.expand(logits.shape[:3])
    if edl:
        man = edl_loss(logits, lab, kl_epoch, cfg.annealing_epochs)
    else:
        man = -torch.log_softmax(logits, -1).gather(-1, lab[..., None])[..., 0]
    man = (man * okf).sum((1, 2)) / denom
    return reg, man, logits, traj


@torch.no_grad()
def validate(net: GripNet, data: _Data, idx: np.ndarray, cfg: TrainConfig) -> dict:
    """Per-member validation metrics under the true maneuver (lists of length ``K``)."""
    k = net.members
    tot = {"n": 0.0, "correct": torch.zeros(k), "ade": torch.zeros(k), "fde": torch.zeros(k)}
    tot["nll"] = torch.zeros(k)
    for start in range(0, len(idx), 128):
        b, label, ok, fut = data.batch(idx[start : start + 128])
        logits, traj = net(b, z=label[None])
        if cfg.edl:
            alpha = torch.nn.functional.softplus(logits) + 1.0
            logp = torch.log(alpha / alpha.sum(-1, keepdim=True))
        else:
            logp = torch.log_softmax(logits, -1)
        okf = ok.to(torch.float32)[None]
        err = torch.linalg.vector_norm(traj[:, :, :, 0] - fut[None], dim=-1)  # (K, B, N, TF)
        tot["n"] += float(okf.sum())
        tot["correct"] += ((logits.argmax(-1) == label[None]) * okf).sum((1, 2))
        tot["ade"] += (err.mean(-1) * okf).sum((1, 2))
        tot["fde"] += (err[..., -1] * okf).sum((1, 2))
        nll = -logp.gather(-1, label[None].expand(k, -1, -1)[..., None])[..., 0]
        tot["nll"] += (nll * okf).sum((1, 2))
    n = max(tot["n"], 1.0)
    out = {key: (tot[key] / n).tolist() for key in ("correct", "ade", "fde", "nll")}
    out["accuracy"] = out.pop("correct")
    out["criterion"] = [a + cfg.lambda_man * m for a, m in zip(out["ade"], out["nll"], strict=True)]
    out["samples"] = int(tot["n"])
    return out


def train(
    windows: SceneWindows,
    cfg: TrainConfig,
    progress: bool = True,
    init: GripNet | None = None,
) -> tuple[GripNet, dict]:
    """Train ``cfg.members`` members (or the EDL model) on ``windows``.

    Args:
        init: start from this network's parameters instead of a random initialisation
            (fine-tuning; ``cfg.init_from`` says where it came from). Its validation figures
            are epoch 0 of the history, and a member none of whose epochs beats them keeps
            its initial parameters.

    Returns:
        The network with every member at its best validation epoch, and the metrics:
        per-epoch history, best epoch per member, final validation figures, timing.

    Raises:
        PredictorError: an EDL model with more than one member; an ``init`` of another
            architecture or member count.
    """
    if cfg.edl and cfg.members != 1:
        raise PredictorError(f"the EDL model has one member; got --members {cfg.members}")
    if init is not None and (init.cfg != cfg.arch or init.members != cfg.members):
        raise PredictorError(
            f"cannot fine-tune from {cfg.init_from or 'the given network'}: it has "
            f"{init.members} members of {init.cfg}, the training asks for {cfg.members} of "
            f"{cfg.arch}"
        )
    old_threads = torch.get_num_threads()
    torch.set_num_threads(cfg.threads)
    torch.use_deterministic_algorithms(True)
    try:
        return _train(windows, cfg, progress, init)
    finally:
        torch.set_num_threads(old_threads)


def _train(
    windows: SceneWindows, cfg: TrainConfig, progress: bool, init: GripNet | None
) -> tuple[GripNet, dict]:
    k = cfg.members
    train_idx, val_idx = split_by_episode(windows, cfg.val_frac, cfg.seed)
    tr, va = _Data(windows.subset(train_idx)), _Data(windows.subset(val_idx))
    if len(tr) == 0:
        raise PredictorError("no training scene holds a target sample")
    has_val = len(va) > 0
    seeds = [cfg.seed * 1000 + i for i in range(k)]
    net = GripNet(cfg.arch, k, seeds=seeds)
    history = []
    if init is not None:
        net.load_state({n: t.detach().clone() for n, t in init.state().items()})
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    shufflers = [torch.Generator().manual_seed(cfg.seed * 1000 + 500 + i) for i in range(k)]
    best = MemberBest(net)
    stale = 0
    if init is not None and has_val:  # the starting point competes as epoch 0
        net.eval()
        val0 = validate(net, va, np.arange(len(va)), cfg)
        best.update(net, val0["criterion"], 0)
        history.append({"epoch": 0, "stage": 0, "seconds": 0.0, "val": val0})
    steps = math.ceil(len(tr) / cfg.batch_scenes)
    t0 = time.perf_counter()
    for epoch in range(cfg.epochs):
        stage = 1 if epoch < cfg.stage1 else 2
        net.train()
        perms = [torch.randperm(len(tr), generator=g).numpy() for g in shufflers]
        sums = torch.zeros(2, k)
        te = time.perf_counter()
        desc = (
            f"{'edl' if cfg.edl else f'members 1-{k}'} epoch {epoch + 1}/{cfg.epochs} stage {stage}"
        )
        bar = tqdm(range(steps), desc=desc, disable=not progress, leave=False, unit="step")
        for s in bar:
            idx = np.concatenate(
                [p[s * cfg.batch_scenes : (s + 1) * cfg.batch_scenes] for p in perms]
            )
            b, label, ok, fut = tr.batch(idx, members=k)
            reg, man, _, _ = _losses(net, b, label, ok, fut, cfg.edl, epoch - cfg.stage1, cfg)
            loss = reg + (cfg.lambda_man * man if stage == 2 else 0.0)
            opt.zero_grad(set_to_none=True)
            loss.sum().backward()
            clip_grad_per_member(net, cfg.grad_clip)
            opt.step()
            sums += torch.stack((reg.detach(), man.detach()))
            bar.set_postfix(
                reg=f"{float(reg.detach().mean()):.3f}", man=f"{float(man.detach().mean()):.3f}"
            )
        bar.close()
        net.eval()
        val = validate(net, va, np.arange(len(va)), cfg) if has_val else {}
        rec = {
            "epoch": epoch + 1,
            "stage": stage,
            "train_reg": (sums[0] / steps).tolist(),
            "train_man": (sums[1] / steps).tolist(),
            "seconds": time.perf_counter() - te,
            "val": val,
        }
        history.append(rec)
        improved = False
        if stage == 2:
            score = val["criterion"] if has_val else rec["train_reg"]
            improved = best.update(net, score, epoch + 1)
            stale = 0 if improved else stale + 1
        if progress and has_val:
            tqdm.write(
                f"epoch {epoch + 1:3d} stage {stage}  val acc "
                + " ".join(f"{a:.3f}" for a in val["accuracy"])
                + "  ADE "
                + " ".join(f"{a:.2f}" for a in val["ade"])
                + "  FDE "
                + " ".join(f"{a:.2f}" for a in val["fde"])
                + f"  ({rec['seconds']:.1f} s)"
            )
        if stage == 2 and stale >= cfg.patience:
            break
    if max(best.epoch) >= 0:
        best.restore(net)
    net.eval()
    total = time.perf_counter() - t0
    final = validate(net, va, np.arange(len(va)), cfg) if has_val else {}
    epochs_run = sum(1 for h in history if h["epoch"] > 0)
    metrics = {
        "history": history,
        "best_epoch": best.epoch,
        "val": final,
        "train_scenes": len(tr),
        "train_samples": tr.samples,
        "val_scenes": len(va),
        "val_samples": va.samples,
        "val_episodes": sorted(int(e) for e in np.unique(windows.episode[val_idx])),
        "epochs_run": epochs_run,
        "train_seconds": total,
        "seconds_per_epoch": total / max(epochs_run, 1),
        "samples_per_second": tr.samples * k * epochs_run / max(total, 1e-9),
    }
    return net, metrics
