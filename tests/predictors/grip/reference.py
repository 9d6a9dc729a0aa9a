"""The stock-ops reference of GRIP+++: one member at a time with ``F.linear``, ``F.conv1d`` and
``torch.gru_cell``, written independently of the batched code it checks.

Not a predictor path: the tests compare ``GripNet.forward`` (the torch path) and, through it,
the C path against it, and ``bench/bench_predictors.py`` times :func:`member_loop_forward` as
the member-by-member baseline of the batched ensemble (its >= 3x target).
"""

from __future__ import annotations

import torch
import torch.nn.functional as fn

from predictors.base import FRAME_DT_S, TF, TH, Z
from predictors.grip.features import SceneBatch
from predictors.grip.model import OUT_SCALE_M, GripNet


def reference_forward(net: GripNet, k: int, batch: SceneBatch) -> tuple[torch.Tensor, torch.Tensor]:
    """Member ``k`` of ``net`` computed with stock torch ops (the check for the batched code).

    Returns:
        ``logits (B, N, Z)`` and local trajectories ``(B, N, Z, TF, 2)`` for every maneuver.
    """
    cfg = net.cfg
    p = {name: t[k] for name, t in net.state().items()}

    def lin(x: torch.Tensor, name: str) -> torch.Tensor:
        return fn.linear(x, p[name + ".w"].T, p[name + ".b"])

    bsz, _, n, _ = batch.node.shape
    c, d, hd = cfg.hidden, cfg.graph_feature, cfg.decoder_hidden
    fv = batch.frame_valid.to(torch.float32)[..., None]
    h = torch.relu(lin(batch.node, "in")) * fv
    near = (batch.pair_valid & (batch.dist_m < cfg.radius_m)).to(torch.float32)
    a_fix = near / near.sum(-1, keepdim=True).clamp_min(1e-6)
    edge = batch.edge.movedim(0, -1)  # (B, TH, N, N, C_EDGE)
    rel = edge[..., :4]  # offset and relative velocity of j in i's frame
    g_fix = torch.einsum("btij,btijc->btic", a_fix, rel)
    for b in range(cfg.blocks):
        w_tr = torch.sigmoid(lin(edge, f"blk{b}.edge")[..., 0]) * near
        a_tr = w_tr / w_tr.sum(-1, keepdim=True).clamp_min(1e-6)
        u = torch.cat(
            (
                h,
                torch.einsum("btij,btjc->btic", a_fix, h),
                torch.einsum("btij,btjc->btic", a_tr, h),
                g_fix,
                torch.einsum("btij,btijc->btic", a_tr, rel),
            ),
            -1,
        )
        u = torch.relu(lin(u, f"blk{b}.graph")) * fv
        x = u.permute(0, 2, 3, 1).reshape(bsz * n, c, TH)
        weight = p[f"blk{b}.tconv.w"].reshape(c, 3, c).permute(2, 0, 1)  # (out, in, tap)
        t = torch.relu(fn.conv1d(x, weight, p[f"blk{b}.tconv.b"], padding=1))
        h = (h + t.reshape(bsz, n, c, TH).permute(0, 3, 1, 2)) * fv
    g = torch.relu(lin(h.permute(0, 2, 1, 3).reshape(bsz, n, TH * c), "g"))
    logits = lin(torch.relu(lin(g, "man1")), "man2")
    x_in = torch.cat(
        (g[:, :, None].expand(-1, -1, Z, -1), p["zemb"][None, None].expand(bsz, n, -1, -1)), -1
    ).reshape(-1, d + cfg.maneuver_embed)
    hx = torch.tanh(lin(x_in, "dec0"))
    states = []
    for _ in range(TF):
        hx = torch.gru_cell(
            x_in, hx, p["gru.w_ih"].T, p["gru.w_hh"].T, p["gru.b_ih"], p["gru.b_hh"]
        )
        states.append(hx)
    delta = lin(torch.stack(states, 1), "out").reshape(bsz, n, Z, TF, 2)
    steps = torch.arange(1, TF + 1, dtype=torch.float32) * FRAME_DT_S
    prior = torch.stack(
        (batch.speed[:, :, None, None] * steps, torch.zeros(bsz, n, 1, TF)), -1
    ).expand(-1, -1, Z, -1, -1)
    assert hd == hx.shape[-1]
    return logits, prior + OUT_SCALE_M * torch.cumsum(delta, 3)


def member_loop_forward(net: GripNet, batch: SceneBatch) -> tuple[torch.Tensor, torch.Tensor]:
    """All members one after another with :func:`reference_forward`, stacked on a K axis."""
    outs = [reference_forward(net, k, batch) for k in range(net.members)]
    return torch.stack([o[0] for o in outs]), torch.stack([o[1] for o in outs])
