"""Deep ensemble of GRIP+++ members evaluated together, and a per-member reference.

:class:`GripPredictor` implements the :class:`~predictors.base.Predictor` protocol for a
stacked :class:`~predictors.grip.model.GripNet` of ``K`` members (the ensemble; members differ by
initialisation seed and data shuffling) or ``K = 1`` (a single model, or the EDL model with
``evidential=True``). All members run in one batched pass: the inference-only
:class:`~predictors.grip.fast.stacked.StackedForward` (same function as ``GripNet.forward``, which
training differentiates, with re-laid-out weights and far fewer ops).

:func:`reference_forward` evaluates ONE member with stock torch ops (``F.linear``,
``F.conv1d``, ``torch.gru_cell``); the tests check that the stacked pass equals the loop over
members to 1e-5 (both the training pass and the inference pass), and the benchmark times the
loop as the baseline.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as fn

from predictors.base import FRAME_DT_S, TF, TH, Prediction, PredictionInput, Z
from predictors.grip.fast import native
from predictors.grip.fast.allocator import keep_inference_buffers
from predictors.grip.fast.stacked import StackedForward, finite_agents
from predictors.grip.features import SceneBatch, build_batch, native_features
from predictors.grip.model import OUT_SCALE_M, GripNet


def evidence(logits: torch.Tensor) -> torch.Tensor:
    """Non-negative evidence of the evidential head (softplus of the raw scores)."""
    return fn.softplus(logits)


class GripPredictor:
    """GRIP+++ ensemble (or single/EDL model) behind the ``Predictor`` protocol.

    Args:
        net: the stacked network (``K`` members).
        evidential: the maneuver head outputs Dirichlet evidence (EDL) instead of logits.
        name: short name used as ``Prediction.source``.
    """

    def __init__(self, net: GripNet, evidential: bool = False, name: str = "") -> None:
        self.net = net.eval()
        self.evidential = evidential
        self.name = name or ("grip_edl" if evidential else f"grip_ens{net.members}")
        self._forward = StackedForward(net)  # inference-only pass, weights re-laid out once
        keep_inference_buffers()  # no fresh mmaps and page faults on every pass

    @property
    def members(self) -> int:
        return self.net.members

    def predict_scenes(
        self,
        hist: np.ndarray,
        valid: np.ndarray,
        kind: np.ndarray,
        agent_mask: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """Predict ``B`` padded scenes at once.

        Args:
            hist: ``(B, N, TH, F)``; valid: ``(B, N, TH)``; kind: ``(B, N)``;
            agent_mask: ``(B, N)`` real agents.

        Returns:
            ``probs (K, B, N, Z)``, ``traj (K, B, N, Z, TF, 2)`` world frame, ``valid (B, N)``
            and, for the evidential model, ``alpha (K, B, N, Z)``.
        """
        lib = self._forward.native_kernels()
        if lib is not None and hist.shape[0] * hist.shape[1] > 0:
            return self._predict_native(hist, valid, kind, agent_mask, lib)
        batch = build_batch(hist, valid, kind, agent_mask)
        with torch.inference_mode():
            logits, world, finite = self._forward.checked(batch)
            out = finalize(logits, world, batch, self.evidential, finite)
        return {key: val.numpy() for key, val in out.items()}

    def _predict_native(
        self,
        hist: np.ndarray,
        valid: np.ndarray,
        kind: np.ndarray,
        agent_mask: np.ndarray | None,
        lib: native.Kernels,
    ) -> dict[str, np.ndarray]:
        """:meth:`predict_scenes` in three C calls on numpy buffers: features, the pass,
        :func:`finalize`. No torch op: each costs a dispatch, and the more so with cold
        caches, as between two steps of the closed loop."""
        feats = native_features(hist, valid, kind, agent_mask, lib.features)
        k, bsz, n = self.members, feats.bsz, feats.n
        logits, probs = np.empty((k, bsz, n, Z), np.float32), np.empty((k, bsz, n, Z), np.float32)
        traj = np.empty((k, bsz, n, Z, TF, 2), np.float32)
        finite, ok = np.empty((bsz, n), np.bool_), np.empty((bsz, n), np.bool_)
        alpha = np.empty((k, bsz, n, Z), np.float32) if self.evidential else None
        self._forward.run_native(
            lib, feats.addr, bsz, n, logits.ctypes.data, traj.ctypes.data, finite.ctypes.data
        )
        lib.finalize(
            k, bsz * n, Z, int(self.evidential), logits.ctypes.data, finite.ctypes.data,
            feats.addr["agent_ok"], feats.addr["origin"], traj.ctypes.data, probs.ctypes.data,
            None if alpha is None else alpha.ctypes.data, ok.ctypes.data,
        )  # fmt: skip
        out = {"probs": probs, "traj": traj, "valid": ok}
        if alpha is not None:
            out["alpha"] = alpha
        return out

    def predict(self, inp: PredictionInput) -> Prediction:
        """Predict every agent of one scene (``K`` members, all ``Z`` maneuvers)."""
        out = self.predict_scenes(inp.hist[None], inp.valid[None], inp.kind[None])
        alpha = out["alpha"][:, 0] if "alpha" in out else None
        return Prediction(
            probs=out["probs"][:, 0],
            traj=out["traj"][:, 0],
            valid=out["valid"][0],
            ids=np.asarray(inp.ids),
            alpha=alpha,
            source=self.name,
        )


def finalize(
    logits: torch.Tensor,
    world: torch.Tensor,
    batch: SceneBatch,
    evidential: bool,
    finite: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """Probabilities, validity and finite placeholders from raw network outputs.

    An agent is invalid if its input was non-finite (``batch.agent_ok`` False) or any of its
    outputs is (``finite (B, N)`` from :meth:`StackedForward.checked`, else computed here);
    its probabilities are then uniform and its trajectory stays at its last (finite)
    position, so nothing non-finite leaves the predictor. Finite logits give finite
    probabilities (softmax subtracts the maximum; softplus evidence does not overflow).
    """
    out: dict[str, torch.Tensor] = {}
    if evidential:
        alpha = evidence(logits) + 1.0
        probs = alpha / alpha.sum(-1, keepdim=True)
    else:
        probs = torch.softmax(logits, -1)
    ok = batch.agent_ok & (finite_agents(logits, world) if finite is None else finite)
    if bool(ok.all()):
        out["probs"], out["traj"], out["valid"] = probs, world, ok
        if evidential:
            out["alpha"] = alpha
        return out
    bad = ~ok
    probs = torch.where(bad[None, ..., None], torch.full_like(probs, 1.0 / Z), probs)
    here = torch.nan_to_num(batch.origin, 0.0, 0.0, 0.0)[None, :, :, None, None]
    world = torch.where(bad[None, :, :, None, None, None], here.expand_as(world), world)
    out["probs"], out["traj"], out["valid"] = probs, world, ok
    if evidential:
        out["alpha"] = torch.where(bad[None, ..., None], torch.ones_like(alpha), alpha)
    return out


def reference_forward(net: GripNet, k: int, batch: SceneBatch) -> tuple[torch.Tensor, torch.Tensor]:
    """Member ``k`` of ``net`` computed with stock torch ops (the check for the stacked code).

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
