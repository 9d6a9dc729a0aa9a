"""The encoders of the Trajectron++-style model: the condition ``x`` from an agent's history
and its neighbours, and the future's encoding ``y_e`` for the posterior.

- **History**: an LSTM (``hist_hidden``) over the agent's ``TH`` node features in its own
  frame (:mod:`predictors.trajectron.features`).
- **Interaction**: one LSTM (``edge_hidden``) per neighbour class ``b`` over the aggregated
  neighbours of that class; its input is ``[onehot(a) (x) agg_b, node]`` for an agent of
  class ``a``, so the weights that read the neighbours are those of the edge type ``(a, b)``
  (9 edge types) while the recurrence is shared per ``b``. Edge types without a neighbour are
  masked (the original's dynamic edges), then combined by additive attention with the
  history encoding as query (the original's ``edge_influence_combine_method``).
  ``x = [h_hist, e_int]``.
- **Future** (training only): a bi-LSTM (``future_hidden`` each way, the forward state
  initialised from the current node features) over the true future in the agent frame.

Functions take the stacked network (:class:`~predictors.trajectron.model.TrajectronNet`) and
evaluate all ``K`` members at once.
"""

from __future__ import annotations

import torch

from predictors.base import TH
from predictors.grip.features import POS_SCALE_M
from predictors.stacked import (
    StackedNet,  # the TrajectronNet (model.py) its functions use
    lin,
    lstm_last,
)
from predictors.trajectron.features import NUM_CLASSES

FUT_IN = 4  # future encoder input: local position and step displacement, scaled


def encode(
    net: StackedNet,
    node: torch.Tensor,
    agg: torch.Tensor,
    present: torch.Tensor,
    cls: torch.Tensor,
) -> torch.Tensor:
    """The condition ``x (K, R, x_dim)``.

    Args:
        node: ``(K|1, R, TH, NODE_IN)`` node features.
        agg: ``(K|1, R, TH, NUM_CLASSES, FE)`` aggregated neighbours per class.
        present: ``(K|1, R, NUM_CLASSES)`` bool edge type present.
        cls: ``(K|1, R)`` int64 own class.
    """
    p = net.p
    k, c = net.members, NUM_CLASSES
    kin, rows = node.shape[:2]
    node_t = node.transpose(1, 2)  # (K|1, TH, R, NODE_IN): time-major for the recurrences
    h_hist = lstm_last(lin(node_t, p("hist.w_ih"), p("hist.b")), p("hist.w_hh"))
    # [onehot(a) (x) agg_b, node] per neighbour class b: (K|1, b, TH, R, C*FE + NODE_IN)
    own = torch.nn.functional.one_hot(cls, c).to(node.dtype)  # (K|1, R, a)
    agg_t = agg.permute(0, 3, 2, 1, 4)  # (K|1, b, TH, R, FE)
    gated = (own[:, None, None, :, :, None] * agg_t[:, :, :, :, None, :]).flatten(-2)
    node_b = node_t[:, None].expand(-1, c, -1, -1, -1)
    inp = torch.cat((gated, node_b), -1).reshape(kin, c, TH * rows, -1)
    xp = torch.matmul(inp, p("edge.w_ih")).add_(p("edge.b")[:, :, None])
    e = lstm_last(xp.view(k, c, TH, rows, -1), p("edge.w_hh"))  # (K, b, R, He)
    e = e.transpose(1, 2)  # (K, R, b, He)
    mask = present.to(e.dtype)[..., None]
    e = e * mask  # absent edge types contribute nothing (dynamic edges)
    score = torch.tanh(lin(e, p("att.w_e")) + lin(h_hist, p("att.w_q"))[:, :, None])
    score = lin(score, p("att.v"))  # (K, R, b, 1)
    score = score.masked_fill(mask == 0, -1e9)
    alpha = torch.softmax(score, 2) * mask  # all-absent rows: zero
    e_int = (alpha * e).sum(2)
    return torch.cat((h_hist, e_int), -1)


def encode_future(net: StackedNet, node_now: torch.Tensor, fut_local: torch.Tensor) -> torch.Tensor:
    """The future ``y_e (K, R, 2 future_hidden)`` by a bi-LSTM.

    Args:
        node_now: ``(K|1, R, NODE_IN)`` current node features.
        fut_local: ``(K|1, R, TF, 2)`` future positions in the agent frame, metres.
    """
    p = net.p
    prev = torch.cat((torch.zeros_like(fut_local[:, :, :1]), fut_local[:, :, :-1]), 2)
    inp = (torch.cat((fut_local, fut_local - prev), -1) / POS_SCALE_M).transpose(1, 2)
    h0 = lin(node_now, p("fut.h0.w"), p("fut.h0.b"))
    c0 = lin(node_now, p("fut.c0.w"), p("fut.c0.b"))
    hf = lstm_last(lin(inp, p("futf.w_ih"), p("futf.b")), p("futf.w_hh"), h0, c0)
    hb = lstm_last(lin(inp, p("futb.w_ih"), p("futb.b")), p("futb.w_hh"), reverse=True)
    return torch.cat((hf, hb), -1)
