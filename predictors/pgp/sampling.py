"""The predictor's sampling path: traversal draws and the latent decoder, fused, world frame.

The same model as :meth:`PGPNet.sample_traversals <predictors.pgp.model.PGPNet>` followed by
:meth:`PGPNet.decode <predictors.pgp.model.PGPNet.decode>` and the rotation into the world
frame, laid out for inference (no gradients; ``K`` members, ``B`` agents, ``S`` samples):

- traversals: every traversal a start node's local graph allows is enumerated once per
  graph (:func:`traversal_paths`, tens per start node); a draw picks a whole traversal by
  its probability under the policy (the product of its decisions' probabilities), one
  uniform per draw, instead of drawing ``max_hops`` decisions one by one. The same
  distribution (tested against the step-by-step sampler), not the same random stream: for a
  given seed the draws differ from the step-by-step sampler's;
- the decoder's first layer, ``(w / sum w) @ agg_v + z @ W_z + (base or the off-map
  context)``, is linear in the aggregation weights ``w``: its traversal part is one batched
  product per enumerated traversal (``P``, tens per agent, not ``S = 64`` draws), which
  each draw reads and adds its latent's product to; the output layer is a second product
  whose weights and bias hold the output scale, the constant-velocity prior, the agent's
  heading and position: it writes world-frame metres directly.

Given the same traversals and latents, the decoder equals ``PGPNet.decode`` and the rotation
to float32 rounding (tested to 1e-4 m on positions of tens of metres;
``tests/predictors/pgp/test_sampling.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.nn import functional as tf

from predictors.base import FRAME_DT_S, TF
from predictors.pgp.model import OUT_SCALE_M, Encoded, PGPBatch, PGPNet, lin

DECODE_ROWS = 4000  # sampled trajectories per decoder product (the hidden layer: 1 MB)


@dataclass(frozen=True)
class TraversalPaths:
    """Every traversal a local graph allows, per start node (built once per graph).

    A traversal from local node 0 takes ``m <= max_hops`` edges, then the end action when
    ``m < max_hops``; its probability is the product of the policy's probabilities of those
    ``L = max_hops`` decisions at most. ``P`` is the most traversals of any start node.

    Attributes:
        step: ``(V_graph, P, L)`` int64 ``node * (E + 1) + action`` of each decision, in the
            policy's flattened ``(V, E + 1)`` layout (absent decisions point at node 0's end
            action, a finite entry, and are masked).
        present: ``(V_graph, P, L)`` float 1 where the decision exists.
        real: ``(V_graph, P)`` float 1 for a traversal, 0 for padding.
        visit: ``(V_graph, P, V)`` float 1 at the local nodes the traversal visits.
    """

    step: torch.Tensor
    present: torch.Tensor
    real: torch.Tensor
    visit: torch.Tensor


def traversal_paths(edges: np.ndarray, max_hops: int) -> TraversalPaths:
    """The :class:`TraversalPaths` of local graphs ``edges (V_graph, V, E)`` (local targets,
    ``-1`` none), by depth-first enumeration (tens of traversals per start node at
    ``max_hops = 4`` on our networks)."""
    n_graph, v, e = edges.shape
    hops = max_hops  # decisions: m edges, then the end action when m < max_hops
    per_start: list[list[tuple[list[int], list[int]]]] = []
    for g in range(n_graph):
        found: list[tuple[list[int], list[int]]] = []
        stack: list[tuple[list[int], list[int]]] = [([0], [])]  # nodes, actions taken
        while stack:
            nodes, acts = stack.pop()
            u = nodes[-1]
            if len(acts) < max_hops:
                found.append((nodes, acts + [e]))  # end here
                for slot in range(e - 1, -1, -1):
                    w = int(edges[g, u, slot])
                    if w >= 0:
                        stack.append((nodes + [w], acts + [slot]))
            else:
                found.append((nodes, acts))
        per_start.append(found)
    p = max(len(f) for f in per_start)
    step = np.full((n_graph, p, hops), e, dtype=np.int64)  # node 0, end action
    present = np.zeros((n_graph, p, hops), dtype=np.float32)
    real = np.zeros((n_graph, p), dtype=np.float32)
    visit = np.zeros((n_graph, p, v), dtype=np.float32)
    for g, found in enumerate(per_start):
        for i, (nodes, acts) in enumerate(found):
            step[g, i, : len(acts)] = [n * (e + 1) + a for n, a in zip(nodes, acts, strict=False)]
            present[g, i, : len(acts)] = 1.0
            real[g, i] = 1.0
            visit[g, i, nodes] = 1.0
    t = torch.from_numpy
    return TraversalPaths(t(step), t(present), t(real), t(visit))


def encode_agents(net: PGPNet, batch: PGPBatch, node_codes: torch.Tensor) -> Encoded:
    """:meth:`PGPNet.encode` of every agent of ``batch``, with the lane-graph part (node
    attention, graph attention, policy) run for the agents on the graph only: an agent
    off the graph (every pedestrian; a third of the closed loop's agents) decodes from its
    own code and the off-map context alone, and its policy and aggregation entries are 0
    (which :func:`draw_traversals` and :func:`decode_world` ignore for it). The same values
    as ``net.encode(batch, node_codes)`` on the graph's agents (to float rounding; tested)."""
    on = batch.on_graph
    if bool(on.all()):
        return net.encode(batch, node_codes)
    p = net.weights()
    h_all = net.agent_codes(batch)  # (K, B, H)
    k, b, _ = h_all.shape
    rows = torch.nonzero(on).flatten()
    v, e = batch.edges.shape[1:]
    log_pi = h_all.new_zeros(k, b, v, e + 1)
    agg_w = h_all.new_zeros(k, b, v)
    agg_v = h_all.new_zeros(k, b, v, p["dec.c"].shape[-1])
    base = lin(h_all, p["dec.a"], p["dec.b"])
    if len(rows):
        part = net.encode(batch, node_codes, rows, h_all=h_all)
        log_pi.index_copy_(1, rows, part.log_pi)
        agg_w.index_copy_(1, rows, part.agg_w)
        agg_v.index_copy_(1, rows, part.agg_v)
    return Encoded(h_all, log_pi, agg_w, agg_v, base, on, batch.speed, batch.edges)


def draw_traversals(
    enc: Encoded, paths: TraversalPaths, start: torch.Tensor, samples: int, gen: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """``S`` traversals per member and agent drawn from the policy, as indices into the
    enumerated traversals: ``weights (K, B, P, V)``, every traversal's normalised aggregation
    weights (``enc.agg_w`` over its visited nodes, summing to 1; all 0 for padding and for
    agents off the graph), and ``idx (K, B, S)`` int64, the traversal of each draw.

    Each draw picks one whole traversal with its probability (one uniform per draw from
    ``gen``, ``(K, B, S)``, by inverse CDF over the enumerated traversals): the distribution of
    drawing the ``max_hops`` decisions one by one (:meth:`PGPNet.sample_traversals`), at a
    fraction of the cost.

    Args:
        enc: the encoding of ``B`` agents.
        paths: the graph's :class:`TraversalPaths`.
        start: ``(B,)`` int64 start node of each agent (``-1``: off the graph).
        samples: ``S``.
        gen: the random generator.
    """
    k, b, v, e1 = enc.log_pi.shape
    safe = start.clamp(min=0)
    # index_select, not a tensor index (aten::index costs several times more)
    step, present = paths.step.index_select(0, safe), paths.present.index_select(0, safe)
    p, hops = step.shape[1:]
    lp = enc.log_pi.reshape(k, b, v * e1)
    pick = torch.gather(lp, 2, step.reshape(1, b, p * hops).expand(k, -1, -1))
    logp = (pick.reshape(k, b, p, hops) * present).sum(-1)  # (K, B, P)
    cdf = (logp.exp() * paths.real.index_select(0, safe)).cumsum(-1)
    u = torch.rand(k, b, samples, generator=gen) * cdf[..., -1:]
    idx = torch.searchsorted(cdf, u, right=True).clamp_(max=p - 1)  # (K, B, S)
    on = enc.on_graph.to(enc.agg_w.dtype)[None, :, None, None]
    w = paths.visit.index_select(0, safe).unsqueeze(0) * (enc.agg_w.unsqueeze(2) * on)
    return w / w.sum(-1, keepdim=True).clamp(min=1e-12), idx


def draw_paths(
    enc: Encoded, paths: TraversalPaths, start: torch.Tensor, samples: int, gen: torch.Generator
) -> torch.Tensor:
    """``(K, B, S, V)`` normalised aggregation weights of ``S`` traversals per member and
    agent drawn from the policy (:func:`draw_traversals`, each draw's row of its traversal's
    weights: ``enc.agg_w`` over the visited nodes, summing to 1, all 0 off the graph)."""
    w, idx = draw_traversals(enc, paths, start, samples, gen)
    k, b, p, v = w.shape
    rows = idx + (torch.arange(k * b) * p).view(k, b, 1)
    return w.reshape(k * b * p, v).index_select(0, rows.reshape(-1)).view(k, b, samples, v)


def decode_world(
    net: PGPNet,
    enc: Encoded,
    weights: torch.Tensor,
    idx: torch.Tensor,
    z: torch.Tensor,
    now: torch.Tensor,
) -> torch.Tensor:
    """World-frame trajectories ``(K, B, S, TF, 2)`` (metres).

    The decoder's first layer is linear in the aggregation weights, so its traversal part
    (``weights @ agg_v`` plus the agent's bias) is computed once per enumerated traversal
    (``P``, tens) rather than per draw (``S = 64``), and each draw reads its traversal's row
    and adds its latent's part.

    Args:
        net: the network (decoder parameters).
        enc: the encoding of ``B`` agents.
        weights: ``(K, B, P, V)`` normalised aggregation weights of the traversals
            (:func:`draw_traversals`; ``P = S`` and ``idx = arange(S)`` decode given draws).
        idx: ``(K, B, S)`` int64 traversal of each draw, ``0 .. P - 1``.
        z: ``(K, B, S, latent)`` latent draws.
        now: ``(B, 3)`` current ``x, y`` (metres) and heading (radians), network frame.
    """
    p = net.weights()
    k, b, n_paths, v = weights.shape
    s, lat = idx.shape[2], z.shape[-1]
    kb = k * b
    on = enc.on_graph[None, :, None]
    bias = enc.base + torch.where(on, 0.0, p["dec.off"][:, None, :])  # (K, B, D)
    d = bias.shape[-1]
    # the first layer's traversal part, (K B P, D): bias + weights @ agg_v per traversal
    ctx = torch.baddbmm(
        bias.reshape(kb, 1, d), weights.reshape(kb, n_paths, v), enc.agg_v.reshape(kb, v, d)
    ).view(kb * n_paths, d)
    rows = (idx + (torch.arange(kb) * n_paths).view(k, b, 1)).view(-1)  # (K B S,)
    wz = p["dec.z"].unsqueeze(1).expand(k, b, lat, d).reshape(kb, lat, d)
    zz = z.reshape(kb, s, lat)
    # output layer in the world frame: rotate the (x, y) columns of each step by the heading
    c, si = torch.cos(now[:, 2]), torch.sin(now[:, 2])  # (B,)
    wo = p["dec.out"].reshape(k, 1, -1, TF, 2) * OUT_SCALE_M  # (K, 1, D, TF, 2)
    wx, wy = wo[..., 0], wo[..., 1]
    cb, sb = c[None, :, None, None], si[None, :, None, None]
    w_world = torch.stack([cb * wx - sb * wy, sb * wx + cb * wy], dim=-1)  # (K, B, D, TF, 2)
    t = torch.arange(1, TF + 1, dtype=z.dtype) * FRAME_DT_S
    bo = p["dec.outb"].reshape(k, 1, TF, 2) * OUT_SCALE_M
    bx = bo[..., 0] + enc.speed[None, :, None] * t  # (K, B, TF) with the prior along x
    by = bo[..., 1].expand(-1, b, -1)
    cb, sb = c[None, :, None], si[None, :, None]
    b_world = torch.stack(
        [cb * bx - sb * by + now[None, :, None, 0], sb * bx + cb * by + now[None, :, None, 1]],
        dim=-1,
    )  # (K, B, TF, 2)
    b_world, w_world = b_world.reshape(kb, 1, TF * 2), w_world.reshape(kb, -1, TF * 2)
    # both layers a chunk of (member, agent) pairs at a time: the chunk's hidden layer stays
    # in the core's cache (the whole one is 6.4 MB at K = 5, B = 50, S = 100; at S = 200
    # chunks of 10 pairs ran 2-3x faster than one product in an A/B on this host, and at
    # S = 100 chunks of 5-50 pairs ran alike: fewer chunks, fewer ops)
    out = torch.empty(kb, s, TF * 2)
    chunk = max(1, DECODE_ROWS // s)
    buf = torch.empty(min(kb, chunk) * s, d)
    for i in range(0, kb, chunk):
        j = min(i + chunk, kb)
        hid = torch.index_select(ctx, 0, rows[i * s : j * s], out=buf[: (j - i) * s])
        hid = hid.view(j - i, s, d).baddbmm_(zz[i:j], wz[i:j])
        tf.leaky_relu(hid, inplace=True)
        torch.baddbmm(b_world[i:j], hid, w_world[i:j], out=out[i:j])
    return out.reshape(k, b, s, TF, 2)
