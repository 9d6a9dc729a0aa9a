"""The decoder of the Trajectron++-style model: a GRU emitting control Gaussians.

A GRU (``decoder_hidden = H``) runs over the ``TF`` steps with input ``[z, x, a_{t-1}]``
(``z`` one-hot, ``x`` the condition, ``a_{t-1}`` the previous control mean; initial state
``tanh`` of a linear map of ``[z, x]``, ``a_0`` a linear map of the current node features)
and emits at each step a bivariate Gaussian over the *control*: mean (2), log standard
deviations (2) and a correlation pre-activation (1), in network units
(:mod:`predictors.trajectron.dynamics` turns them into positions). The previous control's
mean is fed back, so a mode's mean is deterministic given ``(x, z)``.

The fed-back mean ``a_t = h_t W_o + b_o`` enters the next step only through ``a_t W_a``, so
it is folded into the recurrent product: one product per step of ``h_t`` with
:attr:`Folded.w_cat` yields the next step's recurrent gates, the fed-back input and the
step's output at once (the maths is unchanged; tested against a plain GRU). The latent
value's input contributions and every constant bias become one row per value
(:attr:`Folded.table`), the condition's contributions one row per agent (:func:`x_columns`).
:func:`fold` builds both from the parameters: :func:`decode` (what training differentiates)
folds at every call, the inference pass (:mod:`predictors.trajectron.fused`) once per weight
version and with the means alone (``outputs = 2``); both run :func:`run`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from predictors.base import TF
from predictors.stacked import (
    StackedNet,  # the TrajectronNet (model.py) its functions use
    lin,
)

CONTROL_OUT = 5  # mean (2), log standard deviations (2), correlation (1)


@dataclass(frozen=True)
class Folded:
    """The decoder's weights folded for :func:`run` (``H`` hidden, ``O`` outputs per step).

    Attributes:
        w_cat: ``(K, H, 4H + O)``: ``h_t`` to ``[r, u gates (2H) | candidate's recurrent part
            (H) | candidate's fed-back input part (H) | outputs (O)]``.
        table: ``(K, Zl, 4H + O + H)``: per latent value, the constant part of that product
            (the value's input contributions and every bias) and, last, its contribution to
            the initial state's pre-activation.
        w_a: ``(K, 2, 3H)``: the control input's weights (step 0's input is ``a_0``).
        outputs: ``O`` (5: the whole Gaussian; 2: its mean).
    """

    w_cat: torch.Tensor
    table: torch.Tensor
    w_a: torch.Tensor
    outputs: int

    @property
    def hidden(self) -> int:
        return self.w_cat.shape[1]


def fold(p: Callable[[str], torch.Tensor], outputs: int = CONTROL_OUT) -> Folded:
    """The :class:`Folded` weights of the parameters ``p(name)`` (differentiable)."""
    w_a, w_hh, b_hh = p("dec.w_a"), p("dec.w_hh"), p("dec.b_hh")[:, None]
    w_out, b_out = p("dec.out.w")[..., :outputs], p("dec.out.b")[:, None, :outputs]
    hd = w_hh.shape[1]
    w_fb = torch.matmul(w_out[..., :2], w_a)  # (K, H, 3H): h_t -> a_t W_a
    b_fb = torch.matmul(b_out[..., :2], w_a)  # (K, 1, 3H)
    w_cat = torch.cat(
        (w_hh[..., : 2 * hd] + w_fb[..., : 2 * hd], w_hh[..., 2 * hd :], w_fb[..., 2 * hd :],
         w_out), -1,
    )  # fmt: skip
    wz = p("dec.w_z")
    zl = wz.shape[1]
    table = torch.cat(
        (
            wz[..., : 2 * hd] + b_hh[..., : 2 * hd] + b_fb[..., : 2 * hd],
            b_hh[..., 2 * hd :].expand(-1, zl, -1),
            wz[..., 2 * hd :] + b_fb[..., 2 * hd :],
            b_out.expand(-1, zl, -1),
            p("dec.h0.wz"),
        ),
        -1,
    )
    return Folded(w_cat, table, w_a, outputs)


def x_columns(gi_x: torch.Tensor, h0_x: torch.Tensor, outputs: int) -> torch.Tensor:
    """The condition's part of a row of :func:`run`'s input, laid out as
    :attr:`Folded.table`'s rows: ``[gi_x's r, u part | 0 (H) | gi_x's candidate part | 0 (O) |
    h0_x]`` from ``gi_x (..., 3H)`` (``x W_x + b_ih``) and ``h0_x (..., H)`` (``x W_h0 +
    b_h0``). Also lays out weights (``x`` replaced by the identity)."""
    hd = h0_x.shape[-1]
    zero = gi_x.new_zeros((*gi_x.shape[:-1], hd + outputs))
    return torch.cat(
        (gi_x[..., : 2 * hd], zero[..., :hd], gi_x[..., 2 * hd :], zero[..., hd:], h0_x), -1
    )


def run(both: torch.Tensor, a0: torch.Tensor, f: Folded) -> torch.Tensor:
    """The GRU over ``TF`` steps from folded inputs.

    Args:
        both: ``(K, M, 4H + O + H)``: per row, :func:`x_columns` of its condition plus the
            :attr:`Folded.table` row of its latent value.
        a0: ``(K, M, 2)`` the initial control of each row.
        f: the folded weights.

    Returns:
        ``(K, M, TF, O)`` the outputs of every step.
    """
    hd, out = f.hidden, f.outputs
    b_cat = both[..., : 4 * hd + out]
    h = torch.tanh(both[..., 4 * hd + out :])
    # Step 0's input holds a_0, not the fed-back output of h_0: correct the folded part.
    g = torch.baddbmm(b_cat, h, f.w_cat)
    corr = torch.bmm(a0 - g[..., 4 * hd : 4 * hd + 2], f.w_a)
    ru_pre = g[..., : 2 * hd] + corr[..., : 2 * hd]
    n_in = g[..., 3 * hd : 4 * hd] + corr[..., 2 * hd :]
    n_h = g[..., 2 * hd : 3 * hd]
    outs = []
    for _ in range(TF):
        r, u = torch.sigmoid(ru_pre).split(hd, -1)
        cand = torch.tanh(torch.addcmul(n_in, r, n_h))
        h = torch.addcmul(cand, u, h - cand)
        g = torch.baddbmm(b_cat, h, f.w_cat)
        ru_pre, n_h, n_in, step_out = g.split((2 * hd, hd, hd, out), -1)
        outs.append(step_out)
    return torch.stack(outs, 2)


def decode(
    net: StackedNet, x: torch.Tensor, node_now: torch.Tensor, z: torch.Tensor | None
) -> torch.Tensor:
    """Control Gaussians ``(K, R, S, TF, 5)``: mean (2), log std (2), correlation
    pre-activation (1), in network units.

    Args:
        x: ``(K, R, x_dim)`` condition.
        node_now: ``(K|1, R, NODE_IN)`` current node features (initial control).
        z: ``(K, R, S)`` int64 latent values, or None for all ``latent`` values in order.
    """
    p = net.p
    k, rows = x.shape[:2]
    f = fold(p)
    gi_x = lin(x, p("dec.w_x"), p("dec.b_ih"))  # (K, R, 3H)
    h0_x = lin(x, p("dec.h0.wx"), p("dec.h0.b"))
    per_x = x_columns(gi_x, h0_x, f.outputs)  # (K, R, 4H + O + H)
    zl = f.table.shape[1]
    if z is None:
        both = per_x[:, :, None] + f.table[:, None]
    else:
        s = z.shape[2]
        flat = (z + zl * torch.arange(k).view(k, 1, 1)).reshape(-1)
        picked = f.table.reshape(k * zl, -1).index_select(0, flat).view(k, rows, s, -1)
        both = per_x[:, :, None] + picked
    s = both.shape[2]
    a0 = lin(node_now, p("dec.a0.w"), p("dec.a0.b"))  # (K, R, 2)
    a0 = a0[:, :, None].expand(-1, -1, s, -1).reshape(k, rows * s, 2)
    return run(both.reshape(k, rows * s, -1), a0, f).reshape(k, rows, s, TF, f.outputs)
