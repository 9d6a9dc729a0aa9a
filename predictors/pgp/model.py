"""PGP-style network: lane-graph encoding, a traversal policy, a latent-variable decoder.

After Deo, Wolff and Beijbom, "Multimodal trajectory prediction conditioned on lane-graph
traversals" (CoRL 2021), written anew for our data. Every parameter carries a leading member
axis ``K`` (a deep ensemble is one stacked network; ``K = 1`` is a single model), and every
product is batched over it; there is no Python loop over members.

Per member (``H`` hidden width, ``V`` local nodes, ``E`` edge slots, ``S`` samples):

1. Agent encoder: a GRU over the ``TH`` history frames in the agent's frame (x, y, cos and sin
   of the heading change, speed, observed flag), plus a kind embedding: ``h_a (K, B, H)``.
2. Node encoder: a GRU over each lane node's ``P`` poses in the node's own frame (so the code of
   a node is its shape, computed once per graph): ``(K, V_graph, H)``.
3. Agent-node attention: each node of the agent's local graph (the nodes within ``max_hops``
   edges of its start node) is embedded with its geometry in the agent's frame and attends
   to the agent and its ``neighbours`` nearest road users (their codes plus their relative
   position and velocity).
4. GNN: ``gnn_layers`` rounds of masked dot-product attention over the local graph's edges
   (both directions, lateral included, and the node itself), with residual connections.
5. Policy: a logit for each outgoing edge (successor or lateral) and a terminal "end" action of
   every node: ``q_u . k_v / sqrt(H)`` plus a bias per edge type, with the query
   ``q_u = tanh(W_u h_u + W_a h_a)`` and the key ``k_v = W_v h_v`` (the end action scores
   ``w . q_u``); softmax over each node's actions. *Departure*: PGP scores each edge with an
   MLP of ``[h_u, h_v, h_a]``; the bilinear score is one batched product for all node pairs,
   which made training affordable on our two shared cores. The same weights serve every
   edge slot, so they fit any network, whatever its node degrees.
   Trained by behaviour cloning on the true lane path.
6. Traversal aggregation: attention of the agent's query over the nodes a traversal visits.
7. Decoder (LVM): ``leaky_relu(W [h_a, context, z])`` with ``z ~ N(0, I)`` of size ``latent``,
   then a linear layer to ``TF`` displacements, added to a constant-velocity prior, agent frame.

Agents without a start node (pedestrians, anything off the vehicle lanes) use a learned
"off map" context in place of the traversal's: the decoder is then an unconstrained latent
model of the agent's history alone (the documented fallback).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch.nn import functional as tf

from predictors.base import FRAME_DT_S, NUM_KINDS, TF
from predictors.stacked import StackedNet, gru_last

AGENT_IN = 6  # x, y, cos dh, sin dh, speed, observed
NODE_IN = 4  # x, y, cos dh, sin dh in the node's frame
NODE_GEO = 10  # first / middle / last pose x, y and first / last cos, sin in the agent frame
NBR_GEO = 4  # neighbour relative position and velocity in the agent's frame
EDGE_TYPES = 3  # successor, lateral, end
OUT_SCALE_M = 2.0
POS_SCALE_M = 10.0
NODE_SCALE_M = 20.0
SPEED_SCALE_MPS = 10.0


@dataclass(frozen=True)
class PGPConfig:
    """Architecture and sampling hyperparameters (stored in ``config.json``).

    Attributes:
        hidden: width ``H`` of the agent, node, attention and policy layers.
        decoder_hidden: hidden width of the decoder.
        latent: size of the latent vector ``z``.
        gnn_layers: rounds of graph attention over the local lane graph.
        max_nodes: nodes of a local graph (breadth-first from the start node).
        max_hops: edges a traversal may take (and the local graph's radius in edges).
        neighbours: road users each node attends to besides the agent.
        neighbour_radius_m: farthest neighbour considered.
        samples: trajectories sampled per agent and member at inference (``S``; 64 since
            12-17 night, for the speed bars; 100 before: on Table VIII's data 200 gave the
            same minADE as 100, 64 a single-member minADE 0.6% and a meanmaxpADE 1.8%
            higher, with a higher IS median, 0.58 against 0.56; 50 a worse one). PGP
            itself draws 1000 from one model; we draw ``K x S`` from ``K`` members.
        clusters: K-means clusters, the modes ``Z`` of the output.
        train_latents: latent draws per agent in training (winner-takes-all ADE).
    """

    hidden: int = 32
    decoder_hidden: int = 64
    latent: int = 5
    gnn_layers: int = 2
    max_nodes: int = 16
    max_hops: int = 4
    neighbours: int = 6
    neighbour_radius_m: float = 30.0
    samples: int = 64
    clusters: int = 10
    train_latents: int = 8

    def to_dict(self) -> dict:
        return asdict(self)


def param_shapes(cfg: PGPConfig) -> dict[str, tuple[int, ...]]:
    """Shape of every parameter of one member (stacked tensors add a leading ``K``)."""
    h, d = cfg.hidden, cfg.decoder_hidden
    s: dict[str, tuple[int, ...]] = {
        "agru.wi": (AGENT_IN, 3 * h),
        "agru.wh": (h, 3 * h),
        "agru.bi": (3 * h,),
        "agru.bh": (3 * h,),
        "kind": (NUM_KINDS, h),
        "ngru.wi": (NODE_IN, 3 * h),
        "ngru.wh": (h, 3 * h),
        "ngru.bi": (3 * h,),
        "ngru.bh": (3 * h,),
        "nq.w": (h + NODE_GEO, h),
        "nq.b": (h,),
        "ak.w": (h + NBR_GEO, h),
        "ak.b": (h,),
        "av.w": (h + NBR_GEO, h),
        "av.b": (h,),
        "ao.w": (h, h),
        "ao.b": (h,),
    }
    for g in range(cfg.gnn_layers):
        s |= {f"g{g}.q": (h, h), f"g{g}.k": (h, h), f"g{g}.v": (h, h), f"g{g}.o": (h, h)}
        s[f"g{g}.b"] = (h,)
    s |= {
        "pi.u": (h, h),
        "pi.v": (h, h),
        "pi.a": (h, h),
        "pi.end": (h, 1),
        "pi.t": (EDGE_TYPES,),
        "agg.q": (h, h),
        "agg.k": (h, h),
        "dec.c": (h, d),
        "dec.off": (d,),
        "dec.a": (h, d),
        "dec.z": (cfg.latent, d),
        "dec.b": (d,),
        "dec.out": (d, TF * 2),
        "dec.outb": (TF * 2,),
    }
    return s


def _init(name: str, shape: tuple[int, ...], gen: torch.Generator) -> torch.Tensor:
    if len(shape) == 1 or name.endswith((".bi", ".bh")):
        return torch.zeros(shape)
    if name in ("dec.out",):  # start near the constant-velocity prior
        return torch.randn(shape, generator=gen) * 0.01
    fan_in = shape[0]
    return torch.randn(shape, generator=gen) / math.sqrt(fan_in)


def _neg_inf_where_not(ok: torch.Tensor) -> torch.Tensor:
    """An additive float mask: 0 where ``ok``, -inf elsewhere (the values of ``masked_fill``
    with -inf; float adds on these shapes are several times cheaper than the bool ops)."""
    return torch.zeros(ok.shape).masked_fill_(~ok, float("-inf"))


def lin(x: torch.Tensor, w: torch.Tensor, b: torch.Tensor | None = None) -> torch.Tensor:
    """``x (K, ..., in) @ w (K, in, out) + b (K, out)`` batched over the member axis."""
    k = x.shape[0]
    flat = x.reshape(k, -1, x.shape[-1])
    out = torch.bmm(flat, w) if b is None else torch.baddbmm(b.unsqueeze(1), flat, w)
    return out.reshape(*x.shape[:-1], w.shape[-1])


def gru(x: torch.Tensor, p: dict[str, torch.Tensor], prefix: str) -> torch.Tensor:
    """Final state of a GRU (torch's gate layout r, z, n) over ``x (K, M, T, in)``: the
    shared :func:`~predictors.stacked.gru_last` with the weights ``prefix.wi/wh/bi/bh``."""
    return gru_last(x, *(p[f"{prefix}.{n}"] for n in ("wi", "wh", "bi", "bh")))


@dataclass
class PGPBatch:
    """Network inputs for ``B`` agents (torch tensors; built by ``predictors.pgp.features``).

    Attributes:
        hist: ``(B, TH, AGENT_IN)`` agent-frame history features.
        kind: ``(B,)`` int64 kind index.
        speed: ``(B,)`` current speed, m/s (constant-velocity prior).
        on_graph: ``(B,)`` bool, the agent has a start node.
        nodes: ``(B, V)`` int64 graph node of each local node (``-1`` padding).
        node_geo: ``(B, V, NODE_GEO)`` node geometry in the agent's frame.
        edges: ``(B, V, E)`` int64 local target of each edge slot, ``-1`` none.
        edge_type: ``(E,)`` int64 type of each slot (0 successor, 1 lateral).
        adj: ``(B, V, V)`` bool GNN mask (edges in both directions and self loops).
        nbr: ``(B, J)`` int64 neighbour rows in this batch (``-1`` none).
        nbr_geo: ``(B, J, NBR_GEO)`` neighbour geometry in the agent's frame.
    """

    hist: torch.Tensor
    kind: torch.Tensor
    speed: torch.Tensor
    on_graph: torch.Tensor
    nodes: torch.Tensor
    node_geo: torch.Tensor
    edges: torch.Tensor
    edge_type: torch.Tensor
    adj: torch.Tensor
    nbr: torch.Tensor
    nbr_geo: torch.Tensor


@dataclass
class Encoded:
    """What the decoder and the sampler need: agent codes, node codes, policy, aggregation."""

    h_a: torch.Tensor  # (K, B, H)
    log_pi: torch.Tensor  # (K, B, V, E + 1) log-probabilities, last slot = end
    agg_w: torch.Tensor  # (K, B, V) unnormalised attention weights of each node (0 on padding)
    agg_v: torch.Tensor  # (K, B, V, D) node values in decoder units
    base: torch.Tensor  # (K, B, D) decoder pre-activation from the agent alone
    on_graph: torch.Tensor  # (B,)
    speed: torch.Tensor  # (B,)
    edges: torch.Tensor  # (B, V, E) local edge targets


class PGPNet(StackedNet):
    """The stacked PGP network of ``K`` members (:class:`~predictors.stacked.StackedNet`:
    one seeded initialisation per member, parameters by dotted name).

    Args:
        cfg: architecture.
        members: ``K``.
        seeds: one initialisation seed per member (default ``0 .. K - 1``).
    """

    def __init__(self, cfg: PGPConfig, members: int = 1, seeds: list[int] | None = None) -> None:
        super().__init__(cfg, members, seeds, param_shapes(cfg), _init)

    def weights(self) -> dict[str, torch.Tensor]:
        """Parameters by dotted name, each ``(K, ...)`` (for the layers' many reads; read
        it, do not modify it).

        The same dict on every call, built at the first: a prediction reads it four times,
        and building it costs about 0.2 ms (41 ``ParameterDict`` look-ups). The parameters
        are updated in place (training, :meth:`load_state`, ``Module.to``) and never
        replaced, so the dict stays current."""
        cached = self.__dict__.get("_weights")
        if cached is None:
            cached = {name: self.p(name) for name in self.names}
            self.__dict__["_weights"] = cached
        return cached

    def state(self) -> dict[str, torch.Tensor]:
        """Parameters by dotted name, detached, each ``(K, ...)``."""
        return {n: t.detach() for n, t in super().state().items()}

    def encode_nodes(self, node_feats: torch.Tensor) -> torch.Tensor:
        """``(K, V_graph, H)`` codes of every graph node from ``(V_graph, P, NODE_IN)``."""
        k = self.members
        x = node_feats.unsqueeze(0).expand(k, *node_feats.shape)
        return gru(x, self.weights(), "ngru")

    def agent_codes(self, batch: PGPBatch) -> torch.Tensor:
        """``(K, B, H)`` codes of every agent of ``batch``: the history GRU plus the kind
        embedding (what :meth:`encode` attends to and decodes from)."""
        p = self.weights()
        x = batch.hist.unsqueeze(0).expand(self.members, *batch.hist.shape)
        # index_select, not a tensor index: aten::index costs 4-6x more on these shapes
        return gru(x, p, "agru") + p["kind"].index_select(1, batch.kind)

    def encode(
        self,
        batch: PGPBatch,
        node_codes: torch.Tensor,
        rows: torch.Tensor | None = None,
        h_all: torch.Tensor | None = None,
    ) -> Encoded:
        """Everything up to the policy, for the agents ``rows`` of ``batch`` (all when None;
        every agent of the batch is encoded, as a neighbour) and the graph's ``node_codes``;
        ``h_all``: :meth:`agent_codes` of the batch when the caller has them."""
        p = self.weights()
        k = self.members
        hsz = self.cfg.hidden
        if h_all is None:
            h_all = self.agent_codes(batch)  # (K, B_all, H)
        every = rows is None  # all the batch's agents: no row selection to copy
        if every:
            rows = torch.arange(batch.hist.shape[0])

        def pick(t: torch.Tensor) -> torch.Tensor:
            return t if every else t.index_select(0, rows)

        b, v = len(rows), batch.nodes.shape[1]
        h_a = h_all if every else h_all.index_select(1, rows)
        nodes, edges, adj = pick(batch.nodes), pick(batch.edges), pick(batch.adj)
        on_graph, speed = pick(batch.on_graph), pick(batch.speed)
        nbr, nbr_geo = pick(batch.nbr), pick(batch.nbr_geo)

        # agent-node attention: nodes query the agent and its neighbours
        node_ok = nodes >= 0
        codes = node_codes.index_select(1, nodes.clamp(min=0).reshape(-1)).view(k, b, v, hsz)
        geo = pick(batch.node_geo).unsqueeze(0).expand(k, -1, -1, -1)
        q = lin(torch.cat([codes, geo], dim=-1), p["nq.w"], p["nq.b"])
        others = torch.cat([rows.unsqueeze(1), nbr.clamp(min=0)], dim=1)  # (B, J + 1): self first
        others_ok = torch.cat([torch.ones(b, 1, dtype=torch.bool), nbr >= 0], dim=1)
        ogeo = torch.cat([nbr_geo.new_zeros(b, 1, NBR_GEO), nbr_geo], dim=1)
        h_oth = h_all.index_select(1, others.reshape(-1)).view(k, b, -1, hsz)
        kv_in = torch.cat([h_oth, ogeo.unsqueeze(0).expand(k, -1, -1, -1)], dim=-1)
        key = lin(kv_in, p["ak.w"], p["ak.b"])  # (K, B, J + 1, H)
        val = lin(kv_in, p["av.w"], p["av.b"])
        # softmax(q key^T / sqrt(H) + mask) val in one fused op (torch's SDPA; its default
        # scale is 1 / sqrt(H))
        mask = _neg_inf_where_not(others_ok)[None, :, None, :]
        ctx = tf.scaled_dot_product_attention(q, key, val, attn_mask=mask)
        h_n = torch.relu(q + lin(ctx, p["ao.w"], p["ao.b"]))

        # GNN over the local lane graph
        # a large finite mask, not -inf: a padding node's row (no neighbour) then stays
        # finite in the forward and the backward pass; real rows get exactly 0 weight there
        adj_mask = torch.zeros(adj.shape).masked_fill_(~adj, -1e9).unsqueeze(0)
        for g in range(self.cfg.gnn_layers):
            gq = lin(h_n, p[f"g{g}.q"])
            gk = lin(h_n, p[f"g{g}.k"])
            gv = lin(h_n, p[f"g{g}.v"])
            upd = tf.scaled_dot_product_attention(gq, gk, gv, attn_mask=adj_mask)
            h_n = torch.relu(h_n + lin(upd, p[f"g{g}.o"], p[f"g{g}.b"]))
        h_n = h_n * node_ok[None, :, :, None]

        # policy over each node's outgoing edges and the end action: a bilinear score of the
        # node's query (its code and the agent's) with the target's key, plus a bias per edge
        # type; dense over the local graph (one batched product) then read at the edges
        q_pi = torch.tanh(lin(h_n, p["pi.u"]) + lin(h_a, p["pi.a"]).unsqueeze(2))
        k_pi = lin(h_n, p["pi.v"])
        dense = torch.einsum("kbvh,kbuh->kbvu", q_pi, k_pi) / math.sqrt(hsz)
        idx = edges.clamp(min=0).unsqueeze(0).expand(k, -1, -1, -1)
        type_bias = p["pi.t"].index_select(1, batch.edge_type)[:, None, None]  # (K, 1, 1, E)
        edge_logit = torch.gather(dense, 3, idx) + type_bias
        end_logit = lin(q_pi, p["pi.end"]) + p["pi.t"][:, None, None, EDGE_TYPES - 1 :]
        logits = torch.cat([edge_logit, end_logit], dim=3)  # (K, B, V, E + 1)
        slot_ok = torch.cat([edges >= 0, torch.ones(b, v, 1, dtype=torch.bool)], dim=2)
        log_pi = (logits + _neg_inf_where_not(slot_ok).unsqueeze(0)).log_softmax(dim=-1)

        # traversal aggregation weights and decoder pieces
        aq = lin(h_a, p["agg.q"])
        ak = lin(h_n, p["agg.k"])
        sc = torch.einsum("kbh,kbvh->kbv", aq, ak) / math.sqrt(hsz)
        sc = sc + _neg_inf_where_not(node_ok).unsqueeze(0)
        agg_w = torch.exp(sc - sc.amax(dim=-1, keepdim=True).clamp(min=-1e4))
        agg_w = torch.nan_to_num(agg_w) * node_ok.unsqueeze(0)
        agg_v = lin(h_n, p["dec.c"])
        base = lin(h_a, p["dec.a"], p["dec.b"])
        return Encoded(h_a, log_pi, agg_w, agg_v, base, on_graph, speed, edges)

    def decode(self, enc: Encoded, visited: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Trajectories in the agent frame, metres, ``(K, B, S, TF, 2)``.

        Args:
            enc: the encoding of ``B`` agents.
            visited: ``(K, B, S, V)`` float 0/1, the nodes each traversal visits.
            z: ``(K, B, S, latent)`` latent draws.
        """
        p = self.weights()
        k, b, s, _ = visited.shape
        num = torch.einsum("kbsv,kbvd->kbsd", visited * enc.agg_w.unsqueeze(2), enc.agg_v)
        den = torch.einsum("kbsv,kbv->kbs", visited, enc.agg_w).unsqueeze(-1)
        ctx = num / den.clamp(min=1e-12)
        off = p["dec.off"][:, None, None, :].expand(k, b, s, -1)
        ctx = torch.where(enc.on_graph[None, :, None, None], ctx, off)
        hid = tf.leaky_relu(enc.base.unsqueeze(2) + ctx + lin(z, p["dec.z"]))
        out = lin(hid, p["dec.out"], p["dec.outb"]).reshape(k, b, s, TF, 2) * OUT_SCALE_M
        t = torch.arange(1, TF + 1, dtype=out.dtype) * FRAME_DT_S
        prior = torch.zeros(b, TF, 2, dtype=out.dtype)
        prior[:, :, 0] = enc.speed.unsqueeze(1) * t
        return prior[None, :, None] + out

    def sample_traversals(self, enc: Encoded, samples: int, gen: torch.Generator) -> torch.Tensor:
        """``(K, B, S, V)`` visited-node indicators of ``S`` traversals drawn from the policy,
        each starting at local node 0 (the start node) and taking at most ``max_hops`` edges;
        all zeros for agents off the graph."""
        k, b, v, e1 = enc.log_pi.shape
        probs = enc.log_pi.exp()
        edges_local = enc.edges
        cur = torch.zeros(k, b, samples, dtype=torch.long)
        alive = torch.ones(k, b, samples, dtype=torch.bool)
        visited = torch.zeros(k, b, samples, v)
        visited[:, :, :, 0] = 1.0
        bidx = torch.arange(b)[None, :, None]
        for _ in range(self.cfg.max_hops):
            pr = torch.gather(probs, 2, cur.unsqueeze(-1).expand(-1, -1, -1, e1))
            # inverse-CDF draw (torch.multinomial costs several times more on many short rows);
            # a zero-probability slot never has the first cumulative sum >= u
            u = torch.rand(k, b, samples, 1, generator=gen).clamp(min=1e-7)
            act = (pr.cumsum(-1) < u).sum(-1).clamp(max=e1 - 1)
            ended = act == e1 - 1
            nxt = edges_local[bidx, cur, act.clamp(max=e1 - 2)]
            alive = alive & ~ended & (nxt >= 0)
            cur = torch.where(alive, nxt, cur)
            visited.scatter_(3, cur.unsqueeze(-1), 1.0)
        return visited * enc.on_graph[None, :, None, None]
