"""GRIP+++ inference on the C library: the weights re-laid out for ``csrc/forward.c``, and its call.

:class:`NativePass` computes :meth:`predictors.grip.model.GripNet.forward` for every maneuver
followed by :func:`~predictors.grip.features.to_world`, all ``K`` members at once, to float32
rounding (tested to 1e-5 against that torch path). :func:`prepare_weights` re-lays out the
stacked parameters once (again whenever one of them changes) into the tensors the C code reads:

- the neighbour-geometry weights of all blocks and members side by side (``geo_f``), and the
  trainable graphs' edge weights of all blocks and members as one matrix (``edge``);
- one product on ``G`` for the maneuver head's first layer, the GRU's input projection and its
  initial state (``head``); the maneuver-embedding terms precomputed per member (``z.gi``,
  ``z.h0``);
- the GRU in "q-space" (``q = (h + 1) / 2``, so ``tanh(x) = 2 sigmoid(2x) - 1`` and every gate
  is a sigmoid): ``W' = 2 W`` and ``b' = b - sum_rows W``, the candidate gate's inputs and the
  initial state pre-scaled by 2, the output layer's scale folded in (all exact in floating
  point), the bias as an extra row for a constant 1 column (``gru.w``, ``out.wt``).

The pointer tables follow :mod:`predictors.grip.fast.layout`, which the loaded library was
checked against.
"""

from __future__ import annotations

import ctypes

import torch

from predictors.base import FRAME_DT_S, TF, TH, Z
from predictors.grip.fast import layout, native
from predictors.grip.features import C_EDGE, C_IN, SceneBatch
from predictors.grip.model import GEO, OUT_SCALE_M, GripConfig, GripNet


def native_kernels(cfg: GripConfig) -> native.Kernels | None:
    """The C library for ``cfg``, or None when it cannot run it here (native code disabled or
    not buildable, or a width of its products that the vector width does not divide).

    Raises:
        PredictorError: as :func:`predictors.grip.fast.native.kernels`.
    """
    lib = native.kernels(cfg.decoder_hidden, TF)
    if lib is None:
        return None
    widths = (cfg.hidden, cfg.graph_feature, cfg.maneuver_hidden + 4 * cfg.decoder_hidden)
    return lib if all(x % lib.vector_width == 0 for x in widths) else None


class NativePass:
    """The inference pass of a :class:`~predictors.grip.model.GripNet` on the C library.

    Args:
        net: the stacked network; its weights are re-laid out on first use and again after
            any of its parameters changes in place (checked by tensor version counters and
            storage addresses, so loading new weights into ``net`` is picked up).
        lib: from :func:`native_kernels` for ``net.cfg``.
    """

    def __init__(self, net: GripNet, lib: native.Kernels) -> None:
        self.net = net
        self.lib = lib
        self._key: tuple | None = None
        self._params = list(net.parameters())  # listed once: walking the module tree is slow
        self._w: dict[str, torch.Tensor] = {}
        self._w_ptrs: ctypes.Array | None = None  # addresses of self._w, layout.WEIGHTS order

    @property
    def inference(self) -> str:
        """What this pass runs: :attr:`predictors.grip.fast.native.Kernels.inference`."""
        return self.lib.inference

    def weights(self) -> dict[str, torch.Tensor]:
        """The re-laid-out weights (rebuilt if a parameter of ``net`` changed)."""
        key = tuple((p.data_ptr(), p._version) for p in self._params)
        if key != self._key:
            self._w = prepare_weights(self.net)
            self._w_ptrs = _pointer_table(self._w, self.net.cfg.blocks)
            self._key = key
        return self._w

    def __call__(self, batch: SceneBatch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The pass on a :class:`SceneBatch` of ``B`` scenes of ``N > 0`` agents.

        Returns:
            ``logits (K, B, N, Z)``, ``traj (K, B, N, Z, TF, 2)`` float32 in metres, world
            frame, and ``finite (B, N)`` bool: all of the agent's outputs are finite.
        """
        k = self.net.members
        bsz, n = batch.speed.shape
        inputs = {name: getattr(batch, name).contiguous() for name in layout.INPUTS}
        logits, traj = torch.empty(k, bsz, n, Z), torch.empty(k, bsz, n, Z, TF, 2)
        finite = torch.empty(bsz, n, dtype=torch.bool)
        addr = {name: x.data_ptr() for name, x in inputs.items()}
        self.run(addr, bsz, n, logits.data_ptr(), traj.data_ptr(), finite.data_ptr())
        return logits, traj, finite

    def run(self, addr: dict[str, int], bsz: int, n: int, *out: int) -> None:
        """The pass on the scene features at the addresses ``addr``.

        Args:
            addr: :data:`~predictors.grip.fast.layout.INPUTS` field name -> address of that
                :class:`SceneBatch` field (C-contiguous, its dtype), for ``bsz`` scenes of
                ``n > 0`` agents.
            out: addresses of ``logits (K, B, N, Z)`` and ``traj (K, B, N, Z, TF, 2)``
                float32 and ``finite (B, N)`` bytes, written here (see :meth:`__call__`).

        Raises:
            RuntimeError: the library reported a failure (out of memory).
        """
        self.weights()  # the addresses of the current weights (rebuilt if they changed)
        cfg = self.net.cfg
        sizes = {
            "members": self.net.members,
            "scenes": bsz,
            "history_frames": TH,
            "agents": n,
            "hidden": cfg.hidden,
            "graph_feature": cfg.graph_feature,
            "blocks": cfg.blocks,
            "node_features": C_IN,
            "edge_features": C_EDGE,
            "maneuver_hidden": cfg.maneuver_hidden,
            "decoder_hidden": cfg.decoder_hidden,
            "maneuvers": Z,
        }
        size = (ctypes.c_int * len(layout.SIZES))(*(sizes[name] for name in layout.SIZES))
        ptrs = (ctypes.c_void_p * len(layout.INPUTS))(*(addr[name] for name in layout.INPUTS))
        status = self.lib.forward(size, cfg.radius_m, FRAME_DT_S, self._w_ptrs, ptrs, *out)
        if status != 0:
            raise RuntimeError(f"native inference pass failed with status {status}")


def prepare_weights(net: GripNet) -> dict[str, torch.Tensor]:
    """The stacked parameters of ``net`` re-laid out for ``csrc/forward.c`` (see the module
    docstring): keys :data:`~predictors.grip.fast.layout.WEIGHTS` and ``blk{b}.`` +
    :data:`~predictors.grip.fast.layout.BLOCK_WEIGHTS`, contiguous float32 tensors."""
    cfg, k = net.cfg, net.members
    nb, c, d, hd = cfg.blocks, cfg.hidden, cfg.graph_feature, cfg.decoder_hidden
    with torch.no_grad():
        p = {name: t.detach().clone() for name, t in net.state().items()}
        w: dict[str, torch.Tensor] = {"in.w": p["in.w"], "in.b": p["in.b"]}
        edge_w = torch.stack([p[f"blk{b}.edge.w"][..., 0] for b in range(nb)])
        w["edge.w"] = edge_w.reshape(nb * k, C_EDGE)
        w["edge.b"] = torch.stack([p[f"blk{b}.edge.b"] for b in range(nb)]).reshape(nb * k)
        # graph.w rows: h (C), A_fix h (C), A_tr h (C), fixed geometry (GEO), trainable (GEO).
        gw = [p[f"blk{b}.graph.w"] for b in range(nb)]
        geo_f = torch.stack([x[:, 3 * c : 3 * c + GEO] for x in gw])  # (blocks, K, GEO, C)
        w["geo_f.w"] = geo_f.permute(2, 0, 1, 3).reshape(GEO, nb * k * c)
        w["geo_f.b"] = torch.stack([p[f"blk{b}.graph.b"] for b in range(nb)]).reshape(-1)
        for b in range(nb):
            w[f"blk{b}.w_h"] = gw[b][:, :c]
            w[f"blk{b}.w_f"] = gw[b][:, c : 2 * c]
            w[f"blk{b}.w_t"] = gw[b][:, 2 * c : 3 * c]
            w[f"blk{b}.w_gt"] = gw[b][:, 3 * c + GEO :]
            w[f"blk{b}.tconv.w"] = p[f"blk{b}.tconv.w"]
            w[f"blk{b}.tconv.b"] = p[f"blk{b}.tconv.b"]
        w["g.w"], w["g.b"] = p["g.w"], p["g.b"]
        # One product on G: [man1 | GRU input (n gate x2) | initial state (x2, tanh via sigmoid)].
        n2 = torch.ones(3 * hd)
        n2[2 * hd :] = 2.0
        w_ih, w0, emb = p["gru.w_ih"], p["dec0.w"], p["zemb"]
        w["head.w"] = torch.cat((p["man1.w"], w_ih[:, :d] * n2, 2.0 * w0[:, :d]), -1)
        w["head.b"] = torch.cat((p["man1.b"], p["gru.b_ih"] * n2, 2.0 * p["dec0.b"]), -1)
        w["man2.w"], w["man2.b"] = p["man2.w"], p["man2.b"]
        # Hidden product on q = (h + 1) / 2: W' = 2 W, b' = b - sum_rows W (h = 2 q - 1).
        w_ext = torch.cat((p["gru.w_hh"] * n2, OUT_SCALE_M * p["out.w"]), -1)  # (K, H, 3H+2)
        b_ext = torch.cat((p["gru.b_hh"] * n2, OUT_SCALE_M * p["out.b"]), -1) - w_ext.sum(1)
        w_all = torch.cat((2.0 * w_ext, b_ext[:, None]), 1)  # bias row for the 1 column
        w["gru.w"], w["out.wt"] = w_all[..., : 3 * hd], w_all[..., 3 * hd :].transpose(1, 2)
        w["z.gi"] = torch.matmul(emb, w_ih[:, d:]) * n2  # (K, Z, 3H)
        w["z.h0"] = 2.0 * torch.matmul(emb, w0[:, d:])  # (K, Z, H)
        return {key: val.contiguous() for key, val in w.items()}


def _pointer_table(w: dict[str, torch.Tensor], blocks: int) -> ctypes.Array:
    """The addresses of the re-laid-out weights ``w`` for ``grip_forward``, in the order of
    :mod:`~predictors.grip.fast.layout` (kept alive by ``w``, which the caller holds)."""
    names = [*layout.WEIGHTS]
    names += [f"blk{b}.{name}" for b in range(blocks) for name in layout.BLOCK_WEIGHTS]
    if set(names) != set(w):  # a weight the C code would not read, or one it lacks
        raise RuntimeError(f"prepare_weights keys {sorted(w)} differ from the table {names}")
    return (ctypes.c_void_p * len(names))(*(w[name].data_ptr() for name in names))
