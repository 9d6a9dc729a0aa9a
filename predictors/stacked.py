"""Networks whose parameters are stacked over ensemble members, and their layer helpers.

Every model family of predguard (GRIP+++, the Trajectron++-style CVAE, the PGP-style
predictor) keeps its ``K`` members in one network: each parameter carries a leading member
axis ``K`` and every product is batched over it, so there is no Python loop over members.
This module holds what the families share:

- :class:`StackedNet`: the ``nn.Module`` base: parameters by dotted name, each ``(K, ...)``,
  built from one initialisation per member with its own seeded generator (member ``k`` is the
  same whatever the other members' seeds); ``p``, ``state``, ``load_state`` and ``member``.
- :func:`lin`: a per-member linear map of a shared (``K = 1``) or per-member input.
- :func:`lstm_last`: the last state of an LSTM over precomputed input projections (gate order
  i, f, o, g).
- :func:`gru_last`: the last state of a GRU over an input sequence (torch's gate order r, z,
  n and equations).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Self

import torch
from torch import nn

Init = Callable[[str, tuple[int, ...], torch.Generator], torch.Tensor]
"""``init(name, shape, generator) -> tensor``: one member's initial value of a parameter."""


class StackedNet(nn.Module):
    """``K`` members of one architecture, every parameter stacked on a leading axis.

    Subclasses call ``super().__init__(cfg, members, seeds, shapes, init)`` from a constructor
    ``(cfg, members=1, seeds=None)`` (which :meth:`member` calls back).

    Args:
        cfg: the architecture (kept as ``self.cfg``).
        members: ``K``.
        seeds: one initialisation seed per member (default ``0 .. K-1``).
        shapes: one member's shape of every parameter, by dotted name, in a fixed order (the
            order the generator of each member is drawn in).
        init: one member's initial value of a parameter.

    Raises:
        ValueError: ``seeds`` does not hold one seed per member.
    """

    def __init__(
        self,
        cfg: Any,
        members: int,
        seeds: list[int] | None,
        shapes: dict[str, tuple[int, ...]],
        init: Init,
    ) -> None:
        super().__init__()
        self.cfg = cfg
        self.members = members
        seeds = list(range(members)) if seeds is None else list(seeds)
        if len(seeds) != members:
            raise ValueError(f"need one seed per member: {members} members, {len(seeds)} seeds")
        self.names = list(shapes)
        self.params = nn.ParameterDict()
        stacked: dict[str, list[torch.Tensor]] = {name: [] for name in shapes}
        for seed in seeds:
            gen = torch.Generator().manual_seed(int(seed))
            for name, shape in shapes.items():
                stacked[name].append(init(name, shape, gen))
        for name in shapes:
            self.params[name.replace(".", "__")] = nn.Parameter(torch.stack(stacked[name]))

    def p(self, name: str) -> torch.Tensor:
        """The parameter ``name`` (dotted), ``(K, ...)``."""
        return self.params[name.replace(".", "__")]

    def state(self) -> dict[str, torch.Tensor]:
        """Parameters by dotted name, each ``(K, ...)``."""
        return {name: self.p(name) for name in self.names}

    def load_state(self, tensors: dict[str, torch.Tensor]) -> None:
        """Copy ``tensors`` (every parameter by dotted name, ``(K, ...)``) into the network."""
        with torch.no_grad():
            for name in self.names:
                self.p(name).copy_(tensors[name])

    def member(self, k: int) -> Self:
        """Member ``k`` alone as a ``K = 1`` network (a copy)."""
        net = type(self)(self.cfg, 1)
        net.load_state({n: t[k : k + 1].detach() for n, t in self.state().items()})
        return net


def lin(x: torch.Tensor, w: torch.Tensor, b: torch.Tensor | None = None) -> torch.Tensor:
    """Per-member linear map: ``x (K|1, ..., a)`` times ``w (K, a, c)`` plus ``b (K, c)``.

    A ``K = 1`` input is shared by all members (broadcast). Returns ``(K, ..., c)``.
    """
    k = w.shape[0]
    lead = x.shape[1:-1]
    y = torch.matmul(x.reshape(x.shape[0], -1, x.shape[-1]), w)  # broadcasts a K=1 input
    if b is not None:
        y = y + b[:, None]
    return y.reshape(k, *lead, w.shape[-1])


def _lstm_step(
    gates: torch.Tensor, c: torch.Tensor | None, hidden: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """One LSTM update from the summed gate pre-activations (order i, f, o, g); ``c`` None
    is a zero cell state."""
    # the sigmoid runs over all four gates: on the whole contiguous tensor it is faster than
    # on the strided three-quarter slice (measured 1.5x at the edge encoder's shape)
    s_i, s_f, s_o, _ = torch.sigmoid(gates).split(hidden, -1)
    g = torch.tanh(gates[..., 3 * hidden :])
    c = s_i * g if c is None else torch.addcmul(s_f * c, s_i, g)
    return s_o * torch.tanh(c), c


def lstm_last(
    xp: torch.Tensor,
    w_hh: torch.Tensor,
    h: torch.Tensor | None = None,
    c: torch.Tensor | None = None,
    reverse: bool = False,
) -> torch.Tensor:
    """The last hidden state of an LSTM (no peepholes) over precomputed input projections.

    Args:
        xp: ``(..., T, R, 4H)`` input projections plus bias, gates in the order i, f, o, g,
            time before rows (each step's slice is one block); leading axes batch the weights.
        w_hh: ``(..., H, 4H)`` recurrent weights.
        h, c: optional ``(..., R, H)`` initial states (zero by default).
        reverse: run from the last step to the first.

    Returns:
        ``(..., R, H)``.
    """
    hidden = w_hh.shape[-2]
    steps = list(range(xp.shape[-3] - 1, -1, -1) if reverse else range(xp.shape[-3]))
    if h is None and c is None:
        # from zero states the first step's gates are its input projection (h W_hh = 0 and
        # f c = 0 exactly): the same values without the product
        h, c = _lstm_step(xp[..., steps[0], :, :], None, hidden)
        steps = steps[1:]
    if h is None:
        h = xp.new_zeros((*xp.shape[:-3], xp.shape[-2], hidden))
    if c is None:
        c = torch.zeros_like(h)
    for t in steps:
        h, c = _lstm_step(torch.matmul(h, w_hh).add_(xp[..., t, :, :]), c, hidden)
    return h


def gru_last(
    x: torch.Tensor,
    w_ih: torch.Tensor,
    w_hh: torch.Tensor,
    b_ih: torch.Tensor,
    b_hh: torch.Tensor,
    h: torch.Tensor | None = None,
) -> torch.Tensor:
    """The last hidden state of a GRU over ``x``, torch's equations (gate order r, z, n):
    ``r, z = sigmoid(x W_ir + b_ir + h W_hr + b_hr), ...``, ``n = tanh(x W_in + b_in +
    r (h W_hn + b_hn))``, ``h' = (1 - z) n + z h``.

    Written for few ops per step (at tens of rows a step's cost is the count of torch ops,
    not their arithmetic): r and z in one sigmoid, ``n`` with one ``addcmul``, and ``h'`` as
    ``lerp(n, h, z)``.

    Args:
        x: ``(K, M, T, in)`` inputs, ``M`` rows of ``T`` steps.
        w_ih: ``(K, in, 3H)``; w_hh: ``(K, H, 3H)``; b_ih, b_hh: ``(K, 3H)``.
        h: optional ``(K, M, H)`` initial state (zero by default).

    Returns:
        ``(K, M, H)``.
    """
    k, m, steps, _ = x.shape
    hidden = w_hh.shape[1]
    # every step's input projection at once, (K, M, T, 3H); bias and product in one baddbmm
    gi = torch.baddbmm(b_ih[:, None], x.reshape(k, -1, x.shape[-1]), w_ih).view(k, m, steps, -1)
    gi_rz = gi[..., : 2 * hidden].unbind(2)  # T views (K, M, 2H)
    gi_n = gi[..., 2 * hidden :].unbind(2)
    if h is None:
        h = x.new_zeros(k, m, hidden)
    b_hh = b_hh[:, None]
    for t in range(steps):
        gh = torch.baddbmm(b_hh, h, w_hh)  # (K, M, 3H)
        rz = torch.sigmoid(gi_rz[t] + gh[..., : 2 * hidden])
        n = torch.tanh(torch.addcmul(gi_n[t], rz[..., :hidden], gh[..., 2 * hidden :]))
        h = torch.lerp(n, h, rz[..., hidden:])
    return h
