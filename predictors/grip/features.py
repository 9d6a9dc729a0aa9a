"""Input normalisation for GRIP+++: agent-centric node features and pairwise graph geometry.

Frames (the exact choice, so that predictions rotate and translate with the scene):

- **Per-agent frame.** For agent ``i`` the origin is its current position ``p_i`` (history frame
  ``TH - 1``) and the x axis points along its current heading ``h_i``. Every node feature of
  agent ``i`` is expressed in this frame, so node features are invariant to any rotation and
  translation of the whole scene.
- **Graph geometry.** The offset of neighbour ``j`` seen by ``i`` at history frame ``t``,
  ``p_j(t) - p_i(t)``, and the relative velocity, are rotated into ``i``'s current frame; the
  distances ``|p_j(t) - p_i(t)|`` build the adjacency. Both are invariant as well. (World
  positions enter only through such differences; they are stored relative to the scene centre,
  the mean current position of the valid agents, to keep float32 precision.)
- **Outputs** are positions in the agent's frame; :func:`to_world` rotates them by ``h_i`` and
  adds ``p_i``. Hence the whole predictor is equivariant: rotating/translating the scene rotates
  and translates the prediction (tested). Random-rotation augmentation is therefore a no-op and
  is not used.

Scales: positions are divided by :data:`POS_SCALE_M`, speeds by :data:`SPEED_SCALE_MPS`.

Node features per history frame (``C_IN = 8 + NUM_KINDS``): relative position x, y; velocity
x, y (``speed * (cos, sin)(h(t) - h_i)``); ``sin``, ``cos`` of ``h(t) - h_i``; speed; validity;
kind one-hot. Invalid frames are all zero.

Shapes use a leading scene-batch axis ``B``; a single scene has ``B = 1``. Frames are laid out
``(B, TH, N, ...)`` (time before agents) because the graph operation multiplies ``(N, N)``
adjacencies per frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from predictors.base import NUM_KINDS, TH

POS_SCALE_M = 10.0
SPEED_SCALE_MPS = 10.0
C_IN = 8 + NUM_KINDS
C_EDGE = 5  # offset x, y, relative velocity x, y (in i's frame, scaled), distance (scaled)


@dataclass(frozen=True)
class SceneBatch:
    """Normalised model input for ``B`` scenes of ``N`` (padded) agents.

    Attributes:
        node: ``(B, TH, N, C_IN)`` float32 agent-centric node features.
        frame_valid: ``(B, TH, N)`` bool, frame observed (and agent real and finite).
        xv: ``(B, TH, N, 4)`` float32 world position relative to the scene centre (mean current
            position of the valid agents) over ``POS_SCALE_M``, and world velocity over
            ``SPEED_SCALE_MPS``; the model only uses differences ``xv_j - xv_i`` rotated into
            ``i``'s frame, so the centre's choice does not change the prediction.
        rot: ``(B, N, 2)`` float32 ``cos``, ``sin`` of each agent's current heading.
        edge: ``(C_EDGE, B, TH, N, N)`` float32 (channel first, for one fast product),
            geometry of ``j`` (last axis) seen from ``i`` (axis 3) in ``i``'s current frame:
            offset x, y and relative velocity x, y (scaled as ``xv``) and distance over
            ``POS_SCALE_M``; zero where ``pair_valid`` is False.
        dist_m: ``(B, TH, N, N)`` float32 distance ``|p_j(t) - p_i(t)|`` in metres.
        pair_valid: ``(B, TH, N, N)`` bool, both frames valid and ``i != j``.
        speed: ``(B, N)`` float32 current speed in m/s (for the constant-velocity prior).
        origin: ``(B, N, 2)`` float32 world position of each agent frame, metres.
        heading: ``(B, N)`` float32 world heading of each agent frame, radians.
        agent_ok: ``(B, N)`` bool, real agent with a finite input window.
    """

    node: torch.Tensor
    frame_valid: torch.Tensor
    xv: torch.Tensor
    rot: torch.Tensor
    edge: torch.Tensor
    dist_m: torch.Tensor
    pair_valid: torch.Tensor
    speed: torch.Tensor
    origin: torch.Tensor
    heading: torch.Tensor
    agent_ok: torch.Tensor


def sanitize(
    hist: np.ndarray, valid: np.ndarray, agent_mask: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Remove agents whose observed window holds NaN/Inf, before anything mixes agents.

    Args:
        hist: ``(..., N, TH, F)`` history, world frame.
        valid: ``(..., N, TH)`` bool frame validity.
        agent_mask: ``(..., N)`` bool real agents (default: all).

    Returns:
        ``hist`` with non-observed and bad entries zeroed, ``valid`` with bad agents cleared,
        and ``agent_ok (..., N)``: real, current frame observed, and every observed value finite.
    """
    valid = np.asarray(valid, dtype=bool)
    finite = np.isfinite(hist).all(axis=-1) | ~valid  # unobserved frames may hold anything
    agent_ok = finite.all(axis=-1) & valid[..., -1]
    if agent_mask is not None:
        agent_ok &= np.asarray(agent_mask, dtype=bool)
    valid = valid & agent_ok[..., None]
    clean = np.where(valid[..., None], hist, 0.0).astype(np.float32, copy=False)
    return clean, valid, agent_ok


def build_batch(
    hist: np.ndarray | torch.Tensor,
    valid: np.ndarray | torch.Tensor,
    kind: np.ndarray | torch.Tensor,
    agent_mask: np.ndarray | torch.Tensor | None = None,
) -> SceneBatch:
    """Normalise ``B`` scenes.

    Args:
        hist: ``(B, N, TH, F)`` history (x, y, heading, speed), world frame.
        valid: ``(B, N, TH)`` bool.
        kind: ``(B, N)`` int kind index.
        agent_mask: ``(B, N)`` bool real agents (default all).

    Returns:
        The :class:`SceneBatch`; agents with non-finite observed input are dropped from it
        (``agent_ok`` False) so they cannot contaminate their neighbours.
    """
    hist_np = hist.numpy() if isinstance(hist, torch.Tensor) else np.asarray(hist)
    valid_np = valid.numpy() if isinstance(valid, torch.Tensor) else np.asarray(valid)
    mask_np = None
    if agent_mask is not None:
        mask_np = agent_mask.numpy() if isinstance(agent_mask, torch.Tensor) else agent_mask
    clean, valid_np, ok_np = sanitize(hist_np, valid_np, mask_np)
    kind_np = np.minimum(np.maximum(np.asarray(kind, dtype=np.int64), 0), NUM_KINDS - 1)
    # Small per-agent arrays are cheaper in numpy than as torch ops (per-call overhead). Every
    # value is computed with the same correctly rounded float32 operations as the original
    # torch code (trig and the centre's reduction stay in torch), so the features, and above
    # all the distances that threshold the graph, are bit-identical to it.
    h = clean.transpose(3, 0, 2, 1)  # (F, B, TH, N) view
    fv_np = np.ascontiguousarray(valid_np.transpose(0, 2, 1))  # (B, TH, N)
    fvf = fv_np.astype(np.float32)
    bsz, n = fv_np.shape[0], fv_np.shape[2]
    xy, speed = h[:2], h[3]
    yaw = torch.from_numpy(np.ascontiguousarray(h[2]))
    cyaw = np.empty((2, bsz, TH, n), np.float32)  # cos, sin of the heading (torch's trig)
    torch.cos(yaw, out=torch.from_numpy(cyaw[0]))
    torch.sin(yaw, out=torch.from_numpy(cyaw[1]))
    c, s = cyaw[0, :, -1:], cyaw[1, :, -1:]  # (B, 1, N) current heading
    origin = np.ascontiguousarray(clean[:, :, -1, :2])  # (B, N, 2)
    ok_f = ok_np.astype(np.float32)[:, None, :, None]  # (B, 1, N, 1)
    centre = (torch.from_numpy(origin)[:, None] * torch.from_numpy(ok_f)).sum(2, keepdim=True)
    centre = centre.numpy() / np.maximum(ok_f.sum(2, keepdims=True), 1.0)  # (B, 1, 1, 2)
    xv_c = np.empty((4, bsz, TH, n), np.float32)  # channel-first positions, velocities
    np.divide(xy - centre.transpose(3, 0, 1, 2), POS_SCALE_M, out=xv_c[:2])
    np.divide(speed * cyaw, SPEED_SCALE_MPS, out=xv_c[2:])
    xv_c *= fvf

    # Node features in each agent's own current frame.
    node = np.empty((bsz, TH, n, C_IN), np.float32)
    d = xy - origin.transpose(2, 0, 1)[:, :, None]
    rel_cos = cyaw[0] * c + cyaw[1] * s  # cos(yaw - head0)
    rel_sin = cyaw[1] * c - cyaw[0] * s
    speed_s = speed / SPEED_SCALE_MPS
    node[..., 0] = (c * d[0] + s * d[1]) / POS_SCALE_M
    node[..., 1] = (c * d[1] - s * d[0]) / POS_SCALE_M
    node[..., 2] = speed_s * rel_cos
    node[..., 3] = speed_s * rel_sin
    node[..., 4] = rel_sin
    node[..., 5] = rel_cos
    node[..., 6] = speed_s
    node[..., 7] = 1.0
    node[..., 8:] = kind_np[:, None, :, None] == np.arange(NUM_KINDS)  # one-hot kind
    node *= fvf[..., None]

    # Pair geometry, channel-first: j's offset and relative velocity in i's current frame.
    # numpy is faster than torch ops on these (B, TH, N, N) arrays at the loop's sizes; the
    # square root stays torch's (its vectorised sqrt rounds differently), so the values are
    # bit-identical to the torch features the shipped weights were trained on.
    diff = xv_c[..., None, :] - xv_c[..., :, None]  # (4, B, TH, i, j) = x_j - x_i
    dist_t = torch.from_numpy(np.square(diff[0]) + np.square(diff[1])).sqrt_()
    dist = dist_t.numpy()  # the same memory: scaling it in place puts dist_t in metres
    dist *= np.float32(POS_SCALE_M)
    pair_np = fv_np[..., :, None] & fv_np[..., None, :] & ~np.eye(n, dtype=bool)
    ci, si = c[..., None], s[..., None]  # (B, 1, i, 1)
    edge = np.empty((C_EDGE, bsz, TH, n, n), np.float32)
    for p in (0, 2):  # offset, then relative velocity: (c dx + s dy, c dy - s dx)
        np.multiply(diff[p], ci, out=edge[p])
        edge[p] += diff[p + 1] * si
        np.multiply(diff[p + 1], ci, out=edge[p + 1])
        edge[p + 1] -= diff[p] * si
    np.divide(dist, np.float32(POS_SCALE_M), out=edge[4])
    edge *= pair_np
    return SceneBatch(
        node=torch.from_numpy(node),
        frame_valid=torch.from_numpy(fv_np),
        xv=torch.from_numpy(np.ascontiguousarray(xv_c.transpose(1, 2, 3, 0))),
        rot=torch.from_numpy(np.ascontiguousarray(np.stack((c[:, 0], s[:, 0]), -1))),
        edge=torch.from_numpy(edge),
        dist_m=dist_t,
        pair_valid=torch.from_numpy(pair_np),
        speed=torch.from_numpy(np.ascontiguousarray(speed[:, -1])),
        origin=torch.from_numpy(origin),
        heading=yaw[:, -1].contiguous(),
        agent_ok=torch.from_numpy(ok_np),
    )


def split_members(batch: SceneBatch, members: int) -> SceneBatch:
    """A batch of ``K * B`` scenes (member-major) as ``K`` per-member batches of ``B`` scenes.

    Fields become ``(K, B, ...)``; ``edge`` becomes ``(C_EDGE, K, B, ...)``.
    """
    out = {}
    for name in batch.__dataclass_fields__:
        x = getattr(batch, name)
        if name == "edge":
            out[name] = x.reshape(x.shape[0], members, -1, *x.shape[2:])
        else:
            out[name] = x.reshape(members, -1, *x.shape[1:])
    return SceneBatch(**out)


def to_world(local_xy: torch.Tensor, origin: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
    """Agent-frame positions to world positions.

    Args:
        local_xy: ``(K, B, N, ..., 2)`` positions in each agent's frame, metres.
        origin: ``(B, N, 2)`` agent frame origins; heading: ``(B, N)`` radians.

    Returns:
        World positions with the shape of ``local_xy``.
    """
    extra = local_xy.dim() - 4
    shape = (1, *heading.shape, *([1] * extra))
    c, s = torch.cos(heading).reshape(shape), torch.sin(heading).reshape(shape)
    x, y = local_xy[..., 0], local_xy[..., 1]
    out = torch.stack((c * x - s * y, s * x + c * y), -1)
    return out + origin.reshape(1, *origin.shape[:2], *([1] * extra), 2)


def to_local(world_xy: torch.Tensor, origin: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
    """World positions ``(B, N, T, 2)`` into each agent's frame (inverse of :func:`to_world`)."""
    d = world_xy - origin[:, :, None]
    c, s = torch.cos(heading)[..., None], torch.sin(heading)[..., None]
    return torch.stack((c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]), -1)
