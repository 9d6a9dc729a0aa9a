"""A Trajectron++-style CVAE with a GMM decoder through dynamics, ``K`` members stacked.

After Salzmann et al., Trajectron++ (ECCV 2020), written anew for our inputs. Every parameter
carries a leading member axis ``K`` and every pass evaluates all members at once (batched
products, hand-written LSTM/GRU cells); there is no Python loop over members. Shapes use
``R`` for rows (agents, flattened over scenes) and ``S`` for latent values decoded per row.

Per member (sizes from :class:`TrajectronConfig`):

1. **History encoder**: an LSTM (``hist_hidden``) over the agent's ``TH`` node features in
   its own frame (:mod:`predictors.trajectron.features`).
2. **Interaction encoder**: one LSTM (``edge_hidden``) per neighbour class ``b`` over the
   aggregated neighbours of that class; its input is ``[onehot(a) (x) agg_b, node]`` for an
   agent of class ``a``, so the weights that read the neighbours are those of the edge type
   ``(a, b)`` (9 edge types) while the recurrence is shared per ``b``. Edge types without a
   neighbour are masked (the original's dynamic edges), then combined by additive attention
   with the history encoding as query (the original's ``edge_influence_combine_method``).
   ``x = [h_hist, e_int]``.
3. **Latent**: ``z`` one of ``latent = 25`` values; prior ``p(z|x)`` and posterior
   ``q(z|x,y)`` are MLPs with one hidden layer; ``y`` is the future encoded by a bi-LSTM
   (``future_hidden`` each way, forward state initialised from the current node features).
4. **Decoder**: a GRU (``decoder_hidden``) over the ``TF`` steps with input ``[z, x,
   a_{t-1}]`` (initial state from ``[z, x]``, ``a_0`` from the current node features) emits a
   bivariate Gaussian over the *control* at each step: mean, log standard deviations and a
   correlation. The previous control's mean is fed back, so a mode's mean is deterministic.
5. **Dynamics** (:func:`integrate`), in the agent frame, ``dt = FRAME_DT_S``: unicycle for
   vehicles and bicycles (control: yaw rate ``0.5 u0`` rad/s and acceleration ``2 u1``
   m/s^2, midpoint integration; the position covariance propagated by linearising, as the
   original's ``integrate_distribution``), single integrator for pedestrians (control:
   velocity ``v_now + 2 u`` m/s; covariances add). Each ``(z, step)`` is one bivariate
   Gaussian over the position, metres, with a ``POS_FLOOR_M2`` floor.

Losses (:func:`elbo_terms`) follow the original's ``train_loss``: with all 25 values of
``z`` enumerated, ``log p(y_t|x) = logsumexp_z (log q(z|x,y) + log N(y_t; mu_zt, S_zt))``
clipped at ``LOG_P_MAX`` per step and summed over the steps; the KL of the categoricals
``KL(q || p)`` averaged over the batch with a floor (free bits, ``kl_min``); and the mutual
information of ``p`` over the batch (the original's ``mutual_inf_p``, which keeps the
prior from collapsing to one value). ``ELBO = LL - beta KL + MI_p``; ``beta`` is annealed in
training (:func:`kl_weight`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import nn

from predictors.base import FRAME_DT_S, TF, TH
from predictors.grip.features import POS_SCALE_M
from predictors.trajectron.features import FE, NODE_IN, NUM_CLASSES

W_SCALE_RADPS = 0.5  # unicycle yaw-rate control per unit of network output
A_SCALE_MPS2 = 2.0  # unicycle acceleration per unit
V_SCALE_MPS = 2.0  # single-integrator velocity change per unit
POS_FLOOR_M2 = 1e-2  # position variance floor (10 cm standard deviation)
LOG_SIGMA_RANGE = (-6.0, 3.0)
LOG_P_MAX = 6.0  # per-step log-likelihood clip of the original (log_p_yt_xz_max)
FUT_IN = 4  # future encoder input: local position and step displacement, scaled


@dataclass(frozen=True)
class TrajectronConfig:
    """Architecture hyperparameters (stored in the checkpoint's ``config.json``)."""

    hist_hidden: int = 32
    edge_hidden: int = 16
    attention_hidden: int = 16
    future_hidden: int = 16
    latent: int = 25
    latent_hidden: int = 32
    decoder_hidden: int = 16

    @property
    def x_dim(self) -> int:
        return self.hist_hidden + self.edge_hidden

    def to_dict(self) -> dict:
        return asdict(self)


def param_shapes(cfg: TrajectronConfig) -> dict[str, tuple[int, ...]]:
    """Shape of every parameter of one member (the stacked tensors add a leading ``K``)."""
    h, he, ha, hf = cfg.hist_hidden, cfg.edge_hidden, cfg.attention_hidden, cfg.future_hidden
    zl, hp, hd, dx = cfg.latent, cfg.latent_hidden, cfg.decoder_hidden, cfg.x_dim
    c = NUM_CLASSES
    return {
        "hist.w_ih": (NODE_IN, 4 * h),
        "hist.w_hh": (h, 4 * h),
        "hist.b": (4 * h,),
        "edge.w_ih": (c, c * FE + NODE_IN, 4 * he),
        "edge.w_hh": (c, he, 4 * he),
        "edge.b": (c, 4 * he),
        "att.w_e": (he, ha),
        "att.w_q": (h, ha),
        "att.v": (ha, 1),
        "futf.w_ih": (FUT_IN, 4 * hf),
        "futf.w_hh": (hf, 4 * hf),
        "futf.b": (4 * hf,),
        "futb.w_ih": (FUT_IN, 4 * hf),
        "futb.w_hh": (hf, 4 * hf),
        "futb.b": (4 * hf,),
        "fut.h0.w": (NODE_IN, hf),
        "fut.h0.b": (hf,),
        "fut.c0.w": (NODE_IN, hf),
        "fut.c0.b": (hf,),
        "p1.w": (dx, hp),
        "p1.b": (hp,),
        "p2.w": (hp, zl),
        "p2.b": (zl,),
        "q1.w": (dx + 2 * hf, hp),
        "q1.b": (hp,),
        "q2.w": (hp, zl),
        "q2.b": (zl,),
        "dec.h0.wz": (zl, hd),
        "dec.h0.wx": (dx, hd),
        "dec.h0.b": (hd,),
        "dec.a0.w": (NODE_IN, 2),
        "dec.a0.b": (2,),
        "dec.w_z": (zl, 3 * hd),
        "dec.w_x": (dx, 3 * hd),
        "dec.w_a": (2, 3 * hd),
        "dec.b_ih": (3 * hd,),
        "dec.w_hh": (hd, 3 * hd),
        "dec.b_hh": (3 * hd,),
        "dec.out.w": (hd, 5),
        "dec.out.b": (5,),
    }


def _lin(x: torch.Tensor, w: torch.Tensor, b: torch.Tensor | None = None) -> torch.Tensor:
    """Per-member linear map: ``x (K|1, ..., a)`` times ``w (K, a, c)`` plus ``b (K, c)``."""
    k = w.shape[0]
    lead = x.shape[1:-1]
    y = torch.matmul(x.reshape(x.shape[0], -1, x.shape[-1]), w)
    if b is not None:
        y = y + b[:, None]
    return y.reshape(k, *lead, w.shape[-1])


def _lstm_step(
    gates: torch.Tensor, c: torch.Tensor, hidden: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """One LSTM update from the summed gate pre-activations (order i, f, o, g)."""
    # the sigmoid runs over all four gates: on the whole contiguous tensor it is faster than
    # on the strided three-quarter slice (measured 1.5x at the edge encoder's shape)
    s = torch.sigmoid(gates)
    g = torch.tanh(gates[..., 3 * hidden :])
    c = torch.addcmul(s[..., hidden : 2 * hidden] * c, s[..., :hidden], g)
    return s[..., 2 * hidden : 3 * hidden] * torch.tanh(c), c


def _lstm(
    xp: torch.Tensor,
    w_hh: torch.Tensor,
    h: torch.Tensor | None = None,
    c: torch.Tensor | None = None,
    reverse: bool = False,
) -> torch.Tensor:
    """The last hidden state of an LSTM over precomputed input projections.

    Args:
        xp: ``(..., T, R, 4H)`` input projections plus bias, time before rows (each step's
            slice is one contiguous block); leading axes batch the weights.
        w_hh: ``(..., H, 4H)`` recurrent weights.
        h, c: optional ``(..., R, H)`` initial states (zero by default).
        reverse: run from the last step to the first.
    """
    hidden = w_hh.shape[-2]
    if h is None:
        h = xp.new_zeros((*xp.shape[:-3], xp.shape[-2], hidden))
    if c is None:
        c = torch.zeros_like(h)
    steps = range(xp.shape[-3] - 1, -1, -1) if reverse else range(xp.shape[-3])
    for t in steps:
        h, c = _lstm_step(torch.matmul(h, w_hh).add_(xp[..., t, :, :]), c, hidden)
    return h


def kl_weight(step: int, crossover: int, divisor: float, start: float, finish: float) -> float:
    """The original's sigmoid annealing of the KL weight: ``start`` at step 0 rising to
    ``finish``, half-way at ``crossover``, over a width ``crossover / divisor``."""
    width = max(crossover / divisor, 1e-9)
    return start + (finish - start) / (1.0 + math.exp(-(step - crossover) / width))


class TrajectronNet(nn.Module):
    """``K`` stacked Trajectron++-style members.

    Args:
        cfg: architecture.
        members: ``K``.
        seeds: one initialisation seed per member (default ``0 .. K-1``).
    """

    def __init__(
        self, cfg: TrajectronConfig, members: int = 1, seeds: list[int] | None = None
    ) -> None:
        super().__init__()
        self.cfg = cfg
        self.members = members
        seeds = list(range(members)) if seeds is None else list(seeds)
        if len(seeds) != members:
            raise ValueError("need one seed per member")
        shapes = param_shapes(cfg)
        self.names = list(shapes)
        self.params = nn.ParameterDict()
        stacked: dict[str, list[torch.Tensor]] = {name: [] for name in shapes}
        for seed in seeds:
            gen = torch.Generator().manual_seed(int(seed))
            for name, shape in shapes.items():
                stacked[name].append(_init(name, shape, gen))
        for name in shapes:
            self.params[name.replace(".", "__")] = nn.Parameter(torch.stack(stacked[name]))

    def p(self, name: str) -> torch.Tensor:
        return self.params[name.replace(".", "__")]

    def state(self) -> dict[str, torch.Tensor]:
        """Parameters by dotted name, each ``(K, ...)``."""
        return {name: self.p(name) for name in self.names}

    def load_state(self, tensors: dict[str, torch.Tensor]) -> None:
        with torch.no_grad():
            for name in self.names:
                self.p(name).copy_(tensors[name])

    def member(self, k: int) -> TrajectronNet:
        """Member ``k`` alone as a ``K = 1`` network (a copy)."""
        net = TrajectronNet(self.cfg, 1)
        net.load_state({n: t[k : k + 1].detach() for n, t in self.state().items()})
        return net

    # ------------------------------------------------------------------ encoders
    def encode(
        self, node: torch.Tensor, agg: torch.Tensor, present: torch.Tensor, cls: torch.Tensor
    ) -> torch.Tensor:
        """The condition ``x (K, R, x_dim)``.

        Args:
            node: ``(K|1, R, TH, NODE_IN)`` node features.
            agg: ``(K|1, R, TH, NUM_CLASSES, FE)`` aggregated neighbours per class.
            present: ``(K|1, R, NUM_CLASSES)`` bool edge type present.
            cls: ``(K|1, R)`` int64 own class.
        """
        k, c = self.members, NUM_CLASSES
        kin, rows = node.shape[:2]
        node_t = node.transpose(1, 2)  # (K|1, TH, R, NODE_IN): time-major for the recurrences
        h_hist = _lstm(_lin(node_t, self.p("hist.w_ih"), self.p("hist.b")), self.p("hist.w_hh"))
        # [onehot(a) (x) agg_b, node] per neighbour class b: (K|1, b, TH, R, C*FE + NODE_IN)
        own = torch.nn.functional.one_hot(cls, c).to(node.dtype)  # (K|1, R, a)
        agg_t = agg.permute(0, 3, 2, 1, 4)  # (K|1, b, TH, R, FE)
        gated = (own[:, None, None, :, :, None] * agg_t[:, :, :, :, None, :]).flatten(-2)
        node_b = node_t[:, None].expand(-1, c, -1, -1, -1)
        inp = torch.cat((gated, node_b), -1).reshape(kin, c, TH * rows, -1)
        xp = torch.matmul(inp, self.p("edge.w_ih")).add_(self.p("edge.b")[:, :, None])
        e = _lstm(xp.view(k, c, TH, rows, -1), self.p("edge.w_hh"))  # (K, b, R, He)
        e = e.transpose(1, 2)  # (K, R, b, He)
        mask = present.to(e.dtype)[..., None]
        e = e * mask  # absent edge types contribute nothing (dynamic edges)
        score = torch.tanh(_lin(e, self.p("att.w_e")) + _lin(h_hist, self.p("att.w_q"))[:, :, None])
        score = _lin(score, self.p("att.v"))  # (K, R, b, 1)
        score = score.masked_fill(mask == 0, -1e9)
        alpha = torch.softmax(score, 2) * mask  # all-absent rows: zero
        e_int = (alpha * e).sum(2)
        return torch.cat((h_hist, e_int), -1)

    def encode_future(self, node_now: torch.Tensor, fut_local: torch.Tensor) -> torch.Tensor:
        """The future ``y_e (K, R, 2 future_hidden)`` by a bi-LSTM.

        Args:
            node_now: ``(K|1, R, NODE_IN)`` current node features.
            fut_local: ``(K|1, R, TF, 2)`` future positions in the agent frame, metres.
        """
        prev = torch.cat((torch.zeros_like(fut_local[:, :, :1]), fut_local[:, :, :-1]), 2)
        inp = (torch.cat((fut_local, fut_local - prev), -1) / POS_SCALE_M).transpose(1, 2)
        h0 = _lin(node_now, self.p("fut.h0.w"), self.p("fut.h0.b"))
        c0 = _lin(node_now, self.p("fut.c0.w"), self.p("fut.c0.b"))
        hf = _lstm(_lin(inp, self.p("futf.w_ih"), self.p("futf.b")), self.p("futf.w_hh"), h0, c0)
        hb = _lstm(
            _lin(inp, self.p("futb.w_ih"), self.p("futb.b")), self.p("futb.w_hh"), reverse=True
        )
        return torch.cat((hf, hb), -1)

    def prior_logits(self, x: torch.Tensor) -> torch.Tensor:
        """``(K, R, latent)`` logits of ``p(z|x)``."""
        hid = torch.relu(_lin(x, self.p("p1.w"), self.p("p1.b")))
        return _lin(hid, self.p("p2.w"), self.p("p2.b"))

    def posterior_logits(self, x: torch.Tensor, y_e: torch.Tensor) -> torch.Tensor:
        """``(K, R, latent)`` logits of ``q(z|x,y)``."""
        hid = torch.relu(_lin(torch.cat((x, y_e), -1), self.p("q1.w"), self.p("q1.b")))
        return _lin(hid, self.p("q2.w"), self.p("q2.b"))

    # ------------------------------------------------------------------- decoder
    def decode(
        self, x: torch.Tensor, node_now: torch.Tensor, z: torch.Tensor | None
    ) -> torch.Tensor:
        """Control Gaussians ``(K, R, S, TF, 5)``: mean (2), log std (2), correlation
        pre-activation (1), in network units.

        Args:
            x: ``(K, R, x_dim)`` condition.
            node_now: ``(K|1, R, NODE_IN)`` current node features (initial control).
            z: ``(K, R, S)`` int64 latent values, or None for all ``latent`` values in order.

        The GRU's input at step ``t > 0`` holds the previous control mean ``a_t = h_t W_o +
        b_o``, so its contribution ``a_t W_a`` is folded into the recurrent product (one
        product per step also yields the previous step's output); the maths is unchanged.
        """
        cfg = self.cfg
        hd = cfg.decoder_hidden
        k, rows = x.shape[:2]
        gi_x = _lin(x, self.p("dec.w_x"), self.p("dec.b_ih"))  # (K, R, 3H)
        h0_x = _lin(x, self.p("dec.h0.wx"), self.p("dec.h0.b"))
        w_a, w_hh, b_hh = self.p("dec.w_a"), self.p("dec.w_hh"), self.p("dec.b_hh")[:, None]
        w_out, b_out = self.p("dec.out.w"), self.p("dec.out.b")[:, None]
        w_fb = torch.matmul(w_out[..., :2], w_a)  # (K, H, 3H): h_t -> a_t W_a
        b_fb = torch.matmul(b_out[..., :2], w_a)  # (K, 1, 3H)
        w_cat = torch.cat(
            (w_hh[..., : 2 * hd] + w_fb[..., : 2 * hd], w_hh[..., 2 * hd :], w_fb[..., 2 * hd :],
             w_out), -1,
        )  # fmt: skip
        # Per latent value: its input (and initial-state) contribution plus every constant
        # bias of the folded product, (K, Zl, 4H + 5 + H); per agent: the x contribution.
        zl = cfg.latent
        wz = self.p("dec.w_z")
        table = torch.cat(
            (
                wz[..., : 2 * hd] + b_hh[..., : 2 * hd] + b_fb[..., : 2 * hd],
                b_hh[..., 2 * hd :].expand(-1, zl, -1),
                wz[..., 2 * hd :] + b_fb[..., 2 * hd :],
                b_out.expand(-1, zl, -1),
                self.p("dec.h0.wz"),
            ),
            -1,
        )
        zero = x.new_zeros((k, rows, hd))
        per_x = torch.cat(
            (gi_x[..., : 2 * hd], zero, gi_x[..., 2 * hd :], zero[..., :5], h0_x), -1
        )  # (K, R, 4H + 5 + H)
        if z is None:
            both = per_x[:, :, None] + table[:, None]
        else:
            s = z.shape[2]
            flat = (z + zl * torch.arange(k).view(k, 1, 1)).reshape(-1)
            picked = table.reshape(k * zl, -1).index_select(0, flat).view(k, rows, s, -1)
            both = per_x[:, :, None] + picked
        s = both.shape[2]
        both = both.reshape(k, rows * s, -1)
        b_cat = both[..., : 4 * hd + 5]
        h = torch.tanh(both[..., 4 * hd + 5 :])
        a0 = _lin(node_now, self.p("dec.a0.w"), self.p("dec.a0.b"))  # (K, R, 2)
        a0 = a0[:, :, None].expand(-1, -1, s, -1).reshape(k, rows * s, 2)
        # Step 0's input holds a_0, not the fed-back output of h_0: correct the folded part.
        g = torch.baddbmm(b_cat, h, w_cat)
        corr = torch.bmm(a0 - g[..., 4 * hd : 4 * hd + 2], w_a)
        ru_pre = g[..., : 2 * hd] + corr[..., : 2 * hd]
        n_in = g[..., 3 * hd : 4 * hd] + corr[..., 2 * hd :]
        n_h = g[..., 2 * hd : 3 * hd]
        outs = []
        for _ in range(TF):
            r, u = torch.sigmoid(ru_pre).split(hd, -1)
            cand = torch.tanh(torch.addcmul(n_in, r, n_h))
            h = torch.addcmul(cand, u, h - cand)
            g = torch.baddbmm(b_cat, h, w_cat)
            ru_pre, n_h, n_in, out = g.split((2 * hd, hd, hd, 5), -1)
            outs.append(out)
        return torch.stack(outs, 2).reshape(k, rows, s, TF, 5)


def integrate(
    ctrl: torch.Tensor, speed: torch.Tensor, unicycle: torch.Tensor, with_cov: bool
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Positions (and their covariances) of the control Gaussians through the dynamics.

    Args:
        ctrl: ``(K, R, S, TF, 5)`` decoder output (:meth:`TrajectronNet.decode`).
        speed: ``(K|1, R)`` current speed, m/s (the agent frame's x axis is the heading).
        unicycle: ``(K|1, R)`` bool, unicycle (else single integrator).
        with_cov: also propagate the covariances (training, likelihoods).

    Returns:
        ``mean (K, R, S, TF, 2)`` positions in the agent frame, metres, and ``cov (K, R, S,
        TF, 2, 2)`` m^2 (floored by ``POS_FLOOR_M2``) or None.
    """
    dt = FRAME_DT_S
    mu = ctrl[..., :2]
    v0 = speed[:, :, None, None].to(ctrl.dtype)  # (K|1, R, 1, 1)
    uni = unicycle[:, :, None, None]
    # unicycle, midpoint rule, state (x, y, phi, v) from (0, 0, 0, v0)
    w = W_SCALE_RADPS * mu[..., 0]
    acc = A_SCALE_MPS2 * mu[..., 1]
    phi_end = torch.cumsum(w, -1) * dt  # heading after each step
    phi_start = phi_end - w * dt
    v_end = v0 + torch.cumsum(acc, -1) * dt
    v_start = v_end - acc * dt
    phim = phi_start + 0.5 * w * dt
    vm = 0.5 * (v_start + v_end)
    step = torch.stack((vm * torch.cos(phim), vm * torch.sin(phim)), -1) * dt
    pos_uni = torch.cumsum(step, -2)
    # single integrator: velocity = current velocity along x + V_SCALE * u
    vel = V_SCALE_MPS * mu
    vel = torch.stack((vel[..., 0] + v0, vel[..., 1]), -1)
    pos_si = torch.cumsum(vel, -2) * dt
    mean = torch.where(uni[..., None], pos_uni, pos_si)
    if not with_cov:
        return mean, None
    ls = ctrl[..., 2:4].clamp(*LOG_SIGMA_RANGE)
    rho = torch.tanh(ctrl[..., 4]) * 0.999
    sig = torch.exp(ls)
    # control covariances, network units -> physical units per dynamics
    s_uni = sig * torch.tensor([W_SCALE_RADPS, A_SCALE_MPS2], dtype=ctrl.dtype)
    s_si = sig * V_SCALE_MPS
    cov_uni = _unicycle_cov(phim, vm, s_uni, rho, dt)
    var = s_si.square()
    cxy = rho * s_si[..., 0] * s_si[..., 1]
    cov_si_step = torch.stack(
        (torch.stack((var[..., 0], cxy), -1), torch.stack((cxy, var[..., 1]), -1)), -2
    )
    cov_si = torch.cumsum(cov_si_step, -3) * dt * dt
    cov = torch.where(uni[..., None, None], cov_uni, cov_si)
    cov = cov + POS_FLOOR_M2 * torch.eye(2, dtype=ctrl.dtype)
    return mean, cov


def _unicycle_cov(
    phim: torch.Tensor, vm: torch.Tensor, sig: torch.Tensor, rho: torch.Tensor, dt: float
) -> torch.Tensor:
    """Linearised covariance of the unicycle positions ``(..., TF, 2, 2)``.

    State ``s = (p, q)`` with position ``p = (x, y)`` and ``q = (phi, v)``, known at the
    start. The midpoint update's Jacobians at the mean are ``F = [[I, A], [0, I]]`` with
    ``A = dt [[-vm sin, cos], [vm cos, sin]]`` (at the midpoint heading ``phim`` and speed
    ``vm``) and ``G = [[A dt / 2], [dt I]]`` for the control ``(yaw rate, acceleration)``
    with covariance ``S``. ``P <- F P F^T + G S G^T`` in 2x2 blocks is

    - ``Pxx <- Pxx + A Pxs^T + Pxs A^T + A (Pss + dt^2/4 S) A^T``,
    - ``Pxs <- Pxs + A (Pss + dt^2/2 S)``, ``Pss <- Pss + dt^2 S``,

    written out per entry (batched 2x2 products cost far more in their overhead and
    backward reductions than in arithmetic).
    """
    a00, a01 = -dt * vm * torch.sin(phim), dt * torch.cos(phim)  # (..., TF)
    a10, a11 = dt * vm * torch.cos(phim), dt * torch.sin(phim)
    s00, s11 = sig[..., 0].square(), sig[..., 1].square()
    s01 = rho * sig[..., 0] * sig[..., 1]
    zero = torch.zeros_like(vm[..., 0])
    xx00 = xx01 = xx11 = zero  # Pxx (symmetric)
    xs00 = xs01 = xs10 = xs11 = zero  # Pxs
    ss00 = ss01 = ss11 = zero  # Pss (symmetric)
    q1, q2, q3 = 0.25 * dt * dt, 0.5 * dt * dt, dt * dt
    out00, out01, out11 = [], [], []
    for t in range(phim.shape[-1]):
        b00, b01, b10, b11 = a00[..., t], a01[..., t], a10[..., t], a11[..., t]
        c00, c01, c11 = s00[..., t], s01[..., t], s11[..., t]
        m00, m01, m11 = ss00 + q1 * c00, ss01 + q1 * c01, ss11 + q1 * c11
        n00, n01, n11 = ss00 + q2 * c00, ss01 + q2 * c01, ss11 + q2 * c11
        # T = A Pxs^T: T_ij = sum_k A_ik Pxs_jk
        t00 = b00 * xs00 + b01 * xs01
        t01 = b00 * xs10 + b01 * xs11
        t10 = b10 * xs00 + b11 * xs01
        t11 = b10 * xs10 + b11 * xs11
        # U = A M (M symmetric): rows of A times M
        u00, u01 = b00 * m00 + b01 * m01, b00 * m01 + b01 * m11
        u10, u11 = b10 * m00 + b11 * m01, b10 * m01 + b11 * m11
        xx00 = xx00 + 2 * t00 + u00 * b00 + u01 * b01
        xx01 = xx01 + t01 + t10 + u00 * b10 + u01 * b11
        xx11 = xx11 + 2 * t11 + u10 * b10 + u11 * b11
        xs00, xs01 = xs00 + b00 * n00 + b01 * n01, xs01 + b00 * n01 + b01 * n11
        xs10, xs11 = xs10 + b10 * n00 + b11 * n01, xs11 + b10 * n01 + b11 * n11
        ss00, ss01, ss11 = ss00 + q3 * c00, ss01 + q3 * c01, ss11 + q3 * c11
        out00.append(xx00)
        out01.append(xx01)
        out11.append(xx11)
    p00, p01, p11 = torch.stack(out00, -1), torch.stack(out01, -1), torch.stack(out11, -1)
    return torch.stack((torch.stack((p00, p01), -1), torch.stack((p01, p11), -1)), -2)


def gaussian_log_prob(y: torch.Tensor, mean: torch.Tensor, cov: torch.Tensor) -> torch.Tensor:
    """Log density of bivariate Gaussians: ``y, mean (..., 2)``, ``cov (..., 2, 2)`` ->
    ``(...)``."""
    a, b, c = cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1]
    det = (a * c - b * b).clamp_min(1e-12)
    d = y - mean
    quad = (c * d[..., 0] ** 2 - 2 * b * d[..., 0] * d[..., 1] + a * d[..., 1] ** 2) / det
    return -math.log(2 * math.pi) - 0.5 * torch.log(det) - 0.5 * quad


def categorical_kl(logits_q: torch.Tensor, logits_p: torch.Tensor) -> torch.Tensor:
    """``KL(q || p)`` of categoricals given by logits over the last axis (nats)."""
    lq, lp = torch.log_softmax(logits_q, -1), torch.log_softmax(logits_p, -1)
    return (lq.exp() * (lq - lp)).sum(-1)


def batch_mutual_information(logits: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """``H(mean p) - mean H(p)`` over the rows of ``logits (K, R, Z)`` weighted by
    ``weight (K, R)`` (0/1), per member ``(K,)`` (the original's ``mutual_inf_mc``)."""
    logp = torch.log_softmax(logits, -1)
    p = logp.exp()
    n = weight.sum(1).clamp_min(1.0)
    mean_p = (p * weight[..., None]).sum(1) / n[:, None]
    h_mean = -(mean_p * torch.log(mean_p.clamp_min(1e-12))).sum(-1)
    h_each = (-(p * logp).sum(-1) * weight).sum(1) / n
    return h_mean - h_each


@dataclass(frozen=True)
class ElboTerms:
    """Per-member terms ``(K,)`` of one batch (means over its valid rows)."""

    log_likelihood: torch.Tensor
    kl: torch.Tensor
    kl_floored: torch.Tensor
    mutual_info_p: torch.Tensor

    def elbo(self, beta: float) -> torch.Tensor:
        return self.log_likelihood - beta * self.kl_floored + self.mutual_info_p


def elbo_terms(
    mean: torch.Tensor,
    cov: torch.Tensor,
    fut_local: torch.Tensor,
    logits_q: torch.Tensor,
    logits_p: torch.Tensor,
    weight: torch.Tensor,
    kl_min: float,
) -> ElboTerms:
    """The ELBO's terms with every latent value decoded.

    Args:
        mean: ``(K, R, Zl, TF, 2)`` and cov ``(K, R, Zl, TF, 2, 2)`` position Gaussians.
        fut_local: ``(K|1, R, TF, 2)`` true future in the agent frame, metres.
        logits_q, logits_p: ``(K, R, Zl)`` posterior and prior logits.
        weight: ``(K, R)`` 1 for rows that count, 0 for padding.
        kl_min: floor of the batch-mean KL per member (free bits), nats.
    """
    logn = gaussian_log_prob(fut_local[:, :, None], mean, cov)  # (K, R, Zl, TF)
    log_q = torch.log_softmax(logits_q, -1)[..., None]
    ll_t = torch.logsumexp(log_q + logn, 2).clamp(max=LOG_P_MAX)  # (K, R, TF)
    n = weight.sum(1).clamp_min(1.0)
    ll = (ll_t.sum(-1) * weight).sum(1) / n
    kl = (categorical_kl(logits_q, logits_p) * weight).sum(1) / n
    return ElboTerms(ll, kl, kl.clamp_min(kl_min), batch_mutual_information(logits_p, weight))


def _init(name: str, shape: tuple[int, ...], gen: torch.Generator) -> torch.Tensor:
    """Uniform fan-in initialisation (torch's Linear/LSTM/GRU defaults); linear biases zero,
    the output layer small so that training starts near constant controls."""
    lstm = name.startswith(("hist.", "edge.", "futf.", "futb."))
    if name.endswith(".b") and not lstm:
        return torch.zeros(shape)
    if lstm:
        bound = 1.0 / math.sqrt(shape[-1] // 4)  # LSTM: U(-1/sqrt(H), 1/sqrt(H))
    elif name.startswith(("dec.w", "dec.b_")):
        bound = 1.0 / math.sqrt(shape[-1] // 3)  # GRU
    else:
        bound = 1.0 / math.sqrt(shape[-2])
    if name == "dec.out.w":
        bound *= 0.1
    return (torch.rand(shape, generator=gen) * 2 - 1) * bound
