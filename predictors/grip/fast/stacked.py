"""Inference-only stacked forward of GRIP+++: all ``K`` members at once, few and large ops.

:meth:`predictors.grip.model.GripNet.forward` is the differentiable stacked pass used in training.
:class:`StackedForward` computes the same function for inference (no autograd) with the
weights re-laid out once (cached until a parameter changes) so that one scene costs about a
hundred ATen calls, nearly all of them batched matrix products over the member axis:

- shared inputs are multiplied by per-member weights with one broadcast ``baddbmm``;
- the fixed graph ``A_fix`` is the same for all members, so ``A_fix h`` of every member is
  one ``bmm`` with the members side by side in the columns;
- the trainable graphs of all blocks and members come from one product with the edge
  features; the neighbour-geometry terms of all blocks (``u``'s last ``2 * GEO`` columns times
  their weights) are computed before the blocks, so a block is ``h W_h + (A_fix h) W_f +
  (A_tr h) W_tr + const``: three ``baddbmm`` into one buffer, no concatenation;
- the maneuver head's first layer and the decoder's input and initial-state projections share
  one product on ``G``; the maneuver-embedding parts and the constant GRU gate biases are
  precomputed per member;
- the GRU runs on ``q = (h + 1) / 2`` (so ``tanh = 2 sigmoid(2x) - 1`` needs no extra ops): with
  ``W' = 2 W`` and ``b' = b - 1 W`` the hidden product is unchanged, the candidate is
  ``sigmoid(.)`` and the update ``q <- s + u (q - s)``; factors of 2 (tanh pre-scaling, the
  output scale) are folded into the weights, which is exact in floating point;
- rotations (neighbour geometry into the agent frame, trajectories into the world frame) are
  one complex multiplication each;
- where :mod:`predictors.grip.fast.native` can build its C kernels, the whole pass is one C call
  (:meth:`StackedForward._forward_native`, ``csrc/forward.c``); the torch code here is the
  same function, used otherwise and as the kernels' test reference.

The result equals ``GripNet.forward`` followed by :func:`~predictors.grip.features.to_world` and
:func:`predictors.grip.predictor.reference_forward` member by member to float32 rounding (tested
to 1e-5).
"""

from __future__ import annotations

import ctypes

import torch

from predictors.base import FRAME_DT_S, TF, TH, Z
from predictors.grip.fast import native
from predictors.grip.features import C_EDGE, C_IN, SceneBatch
from predictors.grip.model import GEO, OUT_SCALE_M, GripNet


class StackedForward:
    """Fast inference pass of a :class:`~predictors.grip.model.GripNet` (all members together).

    Args:
        net: the stacked network; its weights are re-laid out on first use and again after
            any of its parameters changes in place (checked by tensor version counters and
            storage addresses, so loading new weights into ``net`` is picked up; the parameter
            tensors themselves are listed once, here).
        use_native: run the pass on the C kernels of :mod:`predictors.grip.fast.native` when they
            can be built here (and ``PREDGUARD_NATIVE`` is not ``0``); False: torch ops.
    """

    def __init__(self, net: GripNet, use_native: bool = True) -> None:
        self.net = net
        self.use_native = use_native
        self._key: tuple | None = None
        # listed once: walking the module tree on every call cost 30 us, a tenth of a pass
        self._params = list(net.parameters())
        self._w: dict[str, torch.Tensor] = {}
        self._w_ptrs = None  # the addresses of self._w in the order of csrc/forward.c

    def kernels(self) -> native.Kernels | None:
        """The native kernels for this network's sizes, or None (torch ops)."""
        return native.kernels(self.net.cfg.decoder_hidden, TF) if self.use_native else None

    def native_kernels(self) -> native.Kernels | None:
        """:meth:`kernels` if the C pass can run this network (every width of its products
        divisible by the vector width), else None: the whole pass then runs on torch ops."""
        lib = self.kernels()
        return lib if lib is not None and self._native_widths_ok(lib) else None

    def weights(self) -> dict[str, torch.Tensor]:
        """The re-laid-out weights (rebuilt if a parameter of ``net`` changed)."""
        key = tuple((p.data_ptr(), p._version) for p in self._params)
        if key != self._key:
            self._w = prepare_weights(self.net)
            self._w_ptrs = _pointer_table(self._w, self.net.cfg.blocks)
            self._key = key
        return self._w

    def _native_widths_ok(self, lib: native.Kernels) -> bool:
        """The C pass needs every width of its products divisible by the vector width."""
        cfg = self.net.cfg
        widths = (cfg.hidden, cfg.graph_feature, cfg.maneuver_hidden + 4 * cfg.decoder_hidden)
        return all(x % lib.vector_width == 0 for x in widths)

    def __call__(self, batch: SceneBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """Maneuver scores and world-frame trajectories of every member and maneuver.

        Args:
            batch: a shared batch of ``B`` scenes (fields ``(B, ...)``, as from
                :func:`~predictors.grip.features.build_batch`).

        Returns:
            ``logits (K, B, N, Z)`` and ``traj (K, B, N, Z, TF, 2)`` in metres, world frame.
        """
        return self.checked(batch)[:2]

    def checked(self, batch: SceneBatch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """:meth:`__call__` plus ``finite (B, N)`` bool: every output of the agent (all
        members' logits and trajectories) is finite (free in C, a few reductions on torch)."""
        with torch.inference_mode():
            bsz, n = batch.speed.shape
            if bsz * n == 0:  # nothing to predict (complex views need non-empty tensors)
                k = self.net.members
                empty = torch.zeros(k, bsz, n, Z), torch.zeros(k, bsz, n, Z, TF, 2)
                return *empty, torch.ones(bsz, n, dtype=torch.bool)
            lib = self.native_kernels()
            if lib is not None:
                return self._forward_native(batch, lib)
            w = self.weights()  # once per call: the version check visits every parameter
            logits, world = self._heads(self._encode(batch, w), batch, w)
            return logits, world, finite_agents(logits, world)

    # ------------------------------------------------------------------------- encoder
    def _encode(self, batch: SceneBatch, w: dict[str, torch.Tensor]) -> torch.Tensor:
        """Graph feature ``G (K, B * N, D)``; ``w`` from :meth:`weights`."""
        cfg, k = self.net.cfg, self.net.members
        nb, c = cfg.blocks, cfg.hidden
        bsz, _, n, _ = batch.node.shape
        bt, rows = bsz * TH, bsz * TH * n
        fv: torch.Tensor | None = None  # frame mask, None if every frame is observed
        if not bool(batch.frame_valid.all()):
            fv = batch.frame_valid.reshape(1, rows, 1).to(torch.float32)
        xv = batch.xv.reshape(bt, n, 4)
        # Hidden state h lives in the first C columns of [h | xv]: every graph product then
        # also aggregates the neighbour positions/velocities (skinny products are slow).
        hx = torch.empty(k, bt, n, c + 4)
        hx[..., c:] = xv
        h = hx[..., :c].view(k, rows, c)
        node = batch.node.reshape(1, rows, C_IN).expand(k, -1, -1)
        h.copy_(_masked(torch.baddbmm(w["in.b"], node, w["in.w"]).relu_(), fv))
        # Members side by side in the columns for the shared fixed graph: [h_1 .. h_K | xv].
        hc = torch.empty(bt, n, k * c + 4)
        hc[..., k * c :] = xv

        near = (batch.pair_valid & (batch.dist_m < cfg.radius_m)).to(torch.float32)
        near = near.view(bt, n, n)
        deg = near.sum(-1, keepdim=True)  # (BT, N, 1)
        a_fix = near / deg.clamp_min(1e-6)
        own = (deg > 0).to(torch.float32) * xv  # rows of A sum to 1 where i has neighbours
        # Trainable graphs of every block and member: (blocks * K, BT, N, N). Their row
        # normalisation is applied to the (much smaller) aggregated products instead.
        w_tr = torch.addmm(w["edge.b"], w["edge.w"], batch.edge.reshape(C_EDGE, -1))
        w_tr = w_tr.sigmoid_().view(nb * k, bt, n, n).mul_(near)
        inv_deg_tr = w_tr.sum(-1, keepdim=True).clamp_min_(1e-6).reciprocal_()
        turn = torch.view_as_complex(batch.rot.contiguous()).conj().view(bsz, 1, n, 1)

        const = torch.empty(0)
        for b in range(nb):
            hc[..., : k * c].view(bt, n, k, c).copy_(h.view(k, bt, n, c).permute(1, 2, 0, 3))
            agg_f = torch.bmm(a_fix, hc)  # (BT, N, K * C + 4)
            if b == 0:  # sum_j a_ij (x_j - x_i) in i's frame and its term for every block
                geo_f = _rotate(agg_f[..., k * c :] - own, turn, bsz)  # (rows, 4)
                const = torch.addmm(w["geo_f.b"], geo_f, w["geo_f.w"]).view(rows, nb, k, c)
            agg_f = agg_f[..., : k * c].view(rows, k, c).transpose(0, 1)  # (K, rows, C)
            agg_t = torch.matmul(w_tr[b * k : (b + 1) * k], hx)  # (K, BT, N, C + 4)
            agg_t.mul_(inv_deg_tr[b * k : (b + 1) * k])
            geo_t = _rotate(agg_t[..., c:] - own, turn, bsz)  # (K, rows, 4)
            u = torch.baddbmm(const[:, b].transpose(0, 1), h, w[f"blk{b}.w_h"])
            u.baddbmm_(agg_f, w[f"blk{b}.w_f"])
            u.baddbmm_(agg_t[..., :c].view(k, rows, c), w[f"blk{b}.w_t"])
            _masked(u.baddbmm_(geo_t, w[f"blk{b}.w_gt"]).relu_(), fv)
            y = torch.bmm(u, w[f"blk{b}.tconv.w"]).view(k, bsz, TH, n, 3 * c)  # taps t-1, t, t+1
            t = y[..., c : 2 * c] + w[f"blk{b}.tconv.b"]
            t[:, :, 1:] += y[:, :, :-1, :, :c]  # zero padding at the first frame
            t[:, :, :-1] += y[:, :, 1:, :, 2 * c :]
            _masked(h.add_(t.relu_().view(k, rows, c)), fv)
        flat = h.view(k, bsz, TH, n, c).permute(0, 1, 3, 2, 4).reshape(k, bsz * n, TH * c)
        return torch.baddbmm(w["g.b"], flat, w["g.w"]).relu_()

    def _forward_native(
        self, batch: SceneBatch, lib: native.Kernels
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """:meth:`checked` in one C call (``csrc/forward.c``)."""
        k = self.net.members
        bsz, n = batch.speed.shape
        inputs = {name: getattr(batch, name).contiguous() for name in NATIVE_INPUTS}
        logits, world = torch.empty(k, bsz, n, Z), torch.empty(k, bsz, n, Z, TF, 2)
        finite = torch.empty(bsz, n, dtype=torch.bool)
        addr = {name: x.data_ptr() for name, x in inputs.items()}
        self.run_native(lib, addr, bsz, n, logits.data_ptr(), world.data_ptr(), finite.data_ptr())
        return logits, world, finite

    def run_native(
        self, lib: native.Kernels, addr: dict[str, int], bsz: int, n: int, *out: int
    ) -> None:
        """The C pass on the scene features at the addresses ``addr`` (the
        :data:`NATIVE_INPUTS` fields of a :class:`SceneBatch`, C-contiguous, its dtypes).

        Args:
            lib: from :meth:`native_kernels`.
            addr: field name -> address.
            bsz, n: scenes and (padded) agents.
            out: addresses of ``logits (K, B, N, Z)``, ``traj (K, B, N, Z, TF, 2)`` float32
                and ``finite (B, N)`` bytes, written here (see :meth:`checked`).
        """
        self.weights()  # the addresses of the current weights (rebuilt if they changed)
        cfg, k = self.net.cfg, self.net.members
        ptrs = (ctypes.c_void_p * len(NATIVE_INPUTS))(*(addr[name] for name in NATIVE_INPUTS))
        sizes = (k, bsz, TH, n, cfg.hidden, cfg.graph_feature, cfg.blocks, C_IN, C_EDGE)
        sizes += (cfg.maneuver_hidden, cfg.decoder_hidden, Z)
        status = lib.forward(
            (ctypes.c_int * len(sizes))(*sizes), cfg.radius_m, FRAME_DT_S, self._w_ptrs, ptrs,
            *out,
        )  # fmt: skip
        if status != 0:
            raise RuntimeError(f"native inference pass failed with status {status}")

    # ------------------------------------------------------------------- head, decoder
    def _heads(
        self, g: torch.Tensor, batch: SceneBatch, w: dict[str, torch.Tensor]
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Maneuver logits ``(K, B, N, Z)`` and world-frame trajectories from ``G``."""
        cfg, k = self.net.cfg, self.net.members
        m = cfg.maneuver_hidden
        bsz, n = batch.speed.shape
        pre = torch.baddbmm(w["head.b"], g, w["head.w"])  # (K, BN, M | 3H | H)
        logits = torch.baddbmm(w["man2.b"], pre[..., :m].relu(), w["man2.w"])
        return logits.view(k, bsz, n, Z), self._to_world(self._decode_torch(pre, w), batch)

    @staticmethod
    def _to_world(delta: torch.Tensor, batch: SceneBatch) -> torch.Tensor:
        """Trajectories ``(K, B, N, Z, TF, 2)`` in the world frame, metres, from the summed
        displacements ``(K, 2, TF, B * N * Z)`` of :meth:`_decode_torch`."""
        bsz, n = batch.speed.shape
        k = delta.shape[0]
        delta = delta.view(k, 2, TF, bsz, n, Z)
        ahead = torch.arange(1, TF + 1, dtype=torch.float32).view(TF, 1, 1, 1) * FRAME_DT_S
        lx = delta[:, 0] + batch.speed[:, :, None] * ahead  # constant-velocity prior on x
        ly = delta[:, 1]
        # To the world frame: rotate by the agent heading, add its position.
        world = torch.empty(k, bsz, n, Z, TF, 2)
        wx, wy = world.permute(5, 0, 4, 1, 2, 3)  # each (K, TF, B, N, Z)
        cos, sin = batch.rot[..., 0, None], batch.rot[..., 1, None]  # (B, N, 1)
        torch.mul(lx, cos, out=wx).sub_(ly * sin).add_(batch.origin[..., 0, None])
        torch.mul(lx, sin, out=wy).add_(ly * cos).add_(batch.origin[..., 1, None])
        return world

    def _decode_torch(self, pre: torch.Tensor, w: dict[str, torch.Tensor]) -> torch.Tensor:
        """Displacements ``(K, 2, TF, B * N * Z)`` summed over the steps, on torch ops.

        ``pre (K, B * N, M + 4H)`` is the shared product on ``G`` (see :meth:`_heads`).
        """
        cfg, k = self.net.cfg, self.net.members
        m, hd = cfg.maneuver_hidden, cfg.decoder_hidden
        agents = pre.shape[1]
        gi = pre[:, :, None, m : m + 3 * hd]
        rows = agents * Z
        # Per-row input gate terms: r/u parts are added to the product, n part kept aside.
        gi_ru = torch.add(gi[..., : 2 * hd], w["z.ru"]).view(k, rows, 2 * hd)
        gi_n = torch.add(gi[..., 2 * hd :], w["z.n"]).view(k, rows, hd)
        # States q_0 .. q_TF, each with a constant 1 column: the products then add the biases.
        qa = torch.ones(k, TF + 1, rows, hd + 1)
        q_of, qa_of = qa[..., :hd].unbind(1), qa.unbind(1)
        torch.sigmoid(pre[:, :, None, m + 3 * hd :] + w["z.h0"], out=q_of[0].view(k, agents, Z, hd))
        # Hidden products [r | u | n] of one step, reused by the next: a small working set
        # (one buffer per step would be TF times the cache footprint, for nothing).
        gh = torch.empty(k, rows, 3 * hd)
        ru, r, u, n_h = gh[..., : 2 * hd], gh[..., :hd], gh[..., hd : 2 * hd], gh[..., 2 * hd :]
        s = torch.empty(k, rows, hd)
        w_hid = w["gru.w"]  # (K, H + 1, 3H)
        for step in range(TF):
            torch.bmm(qa_of[step], w_hid, out=gh)
            ru.add_(gi_ru).sigmoid_()
            torch.addcmul(gi_n, r, n_h, out=s).sigmoid_()
            torch.lerp(s, q_of[step], u, out=q_of[step + 1])  # s + u (q - s)
        # Displacements emitted by q_1 .. q_TF in one product, computed transposed (a 2-column
        # output is a slow BLAS shape), then summed over the steps.
        q_all = qa[:, 1:].reshape(k, TF * rows, hd + 1).transpose(1, 2)
        return torch.bmm(w["out.wt"], q_all).view(k, 2, TF, rows).cumsum_(2)


def finite_agents(logits: torch.Tensor, world: torch.Tensor) -> torch.Tensor:
    """``(B, N)`` bool: all of an agent's ``logits (K, B, N, Z)`` and ``world (K, B, N, Z, TF,
    2)`` are finite (a sum is non-finite iff a term is, or it overflows: no trustworthy
    output either)."""
    k, bsz, n = logits.shape[:3]
    total = logits.sum(-1) + world.reshape(k, bsz, n, -1).sum(-1)
    return torch.isfinite(total).all(0)


def _masked(x: torch.Tensor, fv: torch.Tensor | None) -> torch.Tensor:
    """``x * fv`` in place (unobserved frames to zero); nothing to do without a mask."""
    return x if fv is None else x.mul_(fv)


def _rotate(v: torch.Tensor, turn: torch.Tensor, bsz: int) -> torch.Tensor:
    """Rotate pairs: ``(L, B * TH, N, 4)`` world vectors times ``turn (B, 1, N, 1)``.

    Returns ``(L, rows, 4)`` (or ``(rows, 4)`` without a leading axis), rows = B * TH * N.
    """
    lead = v.shape[:-3]
    n = v.shape[-2]
    vc = torch.view_as_complex(v.reshape(*lead, bsz, TH, n, 2, 2))
    out = torch.view_as_real(vc * turn)
    return out.reshape(*lead, bsz * TH * n, 4) if lead else out.reshape(bsz * TH * n, 4)


def prepare_weights(net: GripNet) -> dict[str, torch.Tensor]:
    """Re-lay out the stacked parameters of ``net`` for :class:`StackedForward`."""
    cfg, k = net.cfg, net.members
    nb, c, d, hd = cfg.blocks, cfg.hidden, cfg.graph_feature, cfg.decoder_hidden
    with torch.no_grad():
        p = {name: t.detach().clone() for name, t in net.state().items()}
        w: dict[str, torch.Tensor] = {"in.w": p["in.w"], "in.b": p["in.b"][:, None]}
        edge_w = torch.stack([p[f"blk{b}.edge.w"][..., 0] for b in range(nb)])
        w["edge.w"] = edge_w.reshape(nb * k, C_EDGE)
        w["edge.b"] = torch.stack([p[f"blk{b}.edge.b"] for b in range(nb)]).reshape(nb * k, 1)
        # graph.w rows: h (C), A_fix h (C), A_tr h (C), fixed geometry (GEO), trainable (GEO).
        gw = [p[f"blk{b}.graph.w"] for b in range(nb)]
        geo_f = torch.stack([x[:, 3 * c : 3 * c + GEO] for x in gw])  # (blocks, K, GEO, C)
        w["geo_f.w"] = geo_f.permute(2, 0, 1, 3).reshape(GEO, nb * k * c).contiguous()
        w["geo_f.b"] = torch.stack([p[f"blk{b}.graph.b"] for b in range(nb)]).reshape(-1)
        for b in range(nb):
            w[f"blk{b}.w_h"] = gw[b][:, :c].contiguous()
            w[f"blk{b}.w_f"] = gw[b][:, c : 2 * c].contiguous()
            w[f"blk{b}.w_t"] = gw[b][:, 2 * c : 3 * c].contiguous()
            w[f"blk{b}.w_gt"] = gw[b][:, 3 * c + GEO :].contiguous()
            w[f"blk{b}.tconv.w"] = p[f"blk{b}.tconv.w"]
            w[f"blk{b}.tconv.b"] = p[f"blk{b}.tconv.b"].view(k, 1, 1, 1, c)
        w["g.w"], w["g.b"] = p["g.w"], p["g.b"][:, None]
        # One product on G: [man1 | GRU input (n gate x2) | initial state (x2, tanh via sigmoid)].
        n2 = torch.ones(3 * hd)
        n2[2 * hd :] = 2.0
        w_ih, w0, emb = p["gru.w_ih"], p["dec0.w"], p["zemb"]
        w["head.w"] = torch.cat((p["man1.w"], w_ih[:, :d] * n2, 2.0 * w0[:, :d]), -1)
        w["head.b"] = torch.cat((p["man1.b"], p["gru.b_ih"] * n2, 2.0 * p["dec0.b"]), -1)[:, None]
        w["man2.w"], w["man2.b"] = p["man2.w"], p["man2.b"][:, None]
        # Hidden product on q = (h + 1) / 2: W' = 2 W, b' = b - sum_rows W (h = 2 q - 1).
        w_ext = torch.cat((p["gru.w_hh"] * n2, OUT_SCALE_M * p["out.w"]), -1)  # (K, H, 3H+2)
        b_ext = torch.cat((p["gru.b_hh"] * n2, OUT_SCALE_M * p["out.b"]), -1) - w_ext.sum(1)
        w_all = torch.cat((2.0 * w_ext, b_ext[:, None]), 1)  # bias row for the 1 column
        w["gru.w"], w["out.wt"] = w_all[..., : 3 * hd], w_all[..., 3 * hd :].transpose(1, 2)
        gi_z = torch.matmul(emb, w_ih[:, d:]) * n2  # (K, Z, 3H)
        w["z.gi"] = gi_z  # (K, Z, 3H), for the native decoder
        w["z.ru"] = gi_z[:, None, :, : 2 * hd]  # (K, 1, Z, 2H)
        w["z.n"] = gi_z[:, None, :, 2 * hd :]  # (K, 1, Z, H)
        w["z.h0"] = 2.0 * torch.matmul(emb, w0[:, d:])[:, None]  # (K, 1, Z, H)
        return {key: val.contiguous() for key, val in w.items()}


# the scene features csrc/forward.c reads, in its order (SceneBatch field names)
NATIVE_INPUTS = ("node", "xv", "frame_valid", "pair_valid", "dist_m", "edge", "rot", "speed")
NATIVE_INPUTS += ("origin",)
# the weights of csrc/forward.c's table, in its order; then six per block
_TABLE = ("edge.w", "edge.b", "in.w", "in.b", "geo_f.w", "geo_f.b", "g.w", "g.b", "head.w")
_TABLE += ("head.b", "man2.w", "man2.b", "z.gi", "z.h0", "gru.w", "out.wt")
_BLOCK_TABLE = ("w_h", "w_f", "w_t", "w_gt", "tconv.w", "tconv.b")


def _pointer_table(w: dict[str, torch.Tensor], blocks: int) -> ctypes.Array:
    """The addresses of the re-laid-out weights ``w`` for ``grip_forward`` (kept alive by
    ``w``, which the caller holds)."""
    names = [*_TABLE, *(f"blk{b}.{name}" for b in range(blocks) for name in _BLOCK_TABLE)]
    return (ctypes.c_void_p * len(names))(*(w[name].data_ptr() for name in names))
