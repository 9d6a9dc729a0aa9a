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
    clean = np.where(valid[..., None], hist, 0.0).astype(np.float32)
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
    kind_np = np.clip(np.asarray(kind, dtype=np.int64), 0, NUM_KINDS - 1)
    h = torch.from_numpy(np.ascontiguousarray(clean.transpose(0, 2, 1, 3)))  # (B, TH, N, F)
    fv = torch.from_numpy(np.ascontiguousarray(valid_np.transpose(0, 2, 1)))  # (B, TH, N)
    fvf = fv.to(torch.float32)[..., None]

    xy, yaw, speed = h[..., :2], h[..., 2], h[..., 3:4]
    origin = xy[:, -1]  # (B, N, 2)
    head0 = yaw[:, -1]  # (B, N)
    cyaw = torch.stack((torch.cos(yaw), torch.sin(yaw)), -1)  # (B, TH, N, 2)
    cs0 = cyaw[:, -1]  # (B, N, 2) cos, sin of the current heading
    vel = speed * cyaw  # world velocity (B, TH, N, 2)
    ok_f = torch.from_numpy(ok_np).to(torch.float32)[:, None, :, None]  # (B, 1, N, 1)
    centre = (origin[:, None] * ok_f).sum(2, keepdim=True) / ok_f.sum(2, keepdim=True).clamp_min(1)
    xv = torch.cat(((xy - centre) / POS_SCALE_M, vel / SPEED_SCALE_MPS), -1) * fvf

    # Node features in each agent's own current frame.
    c, s = cs0[:, None, :, 0:1], cs0[:, None, :, 1:2]  # (B, 1, N, 1)
    rel_cos = cyaw[..., 0:1] * c + cyaw[..., 1:2] * s  # cos(yaw - head0)
    rel_sin = cyaw[..., 1:2] * c - cyaw[..., 0:1] * s
    d = xy - origin[:, None]
    pos_local = torch.cat(
        (c * d[..., 0:1] + s * d[..., 1:2], c * d[..., 1:2] - s * d[..., 0:1]), -1
    )
    onehot = np.zeros((*kind_np.shape, NUM_KINDS), np.float32)
    np.put_along_axis(onehot, kind_np[..., None], 1.0, -1)
    node = torch.cat(
        (
            pos_local / POS_SCALE_M,
            speed / SPEED_SCALE_MPS * torch.cat((rel_cos, rel_sin), -1),
            rel_sin,
            rel_cos,
            speed / SPEED_SCALE_MPS,
            torch.ones_like(speed),
            torch.from_numpy(onehot)[:, None].expand(-1, TH, -1, -1),
        ),
        -1,
    )
    node = node * fvf

    # Pair geometry: j's offset and relative velocity, rotated into i's current frame.
    n = xy.shape[2]
    diff = xv[:, :, None, :, :] - xv[:, :, :, None, :]  # (B, TH, i, j, 4) = x_j - x_i
    dist = (diff[..., 0].square() + diff[..., 1].square()).sqrt() * POS_SCALE_M
    pair_valid = fv[..., :, None] & fv[..., None, :] & ~torch.eye(n, dtype=torch.bool)
    ci, si = cs0[:, None, :, None, 0:1], cs0[:, None, :, None, 1:2]  # (B, 1, i, 1, 1)
    ci, si = ci[..., 0], si[..., 0]
    dx, dy, dvx, dvy = diff.unbind(-1)
    edge = torch.stack(
        (
            ci * dx + si * dy,
            ci * dy - si * dx,
            ci * dvx + si * dvy,
            ci * dvy - si * dvx,
            dist / POS_SCALE_M,
        )
    )
    edge = edge * pair_valid
    return SceneBatch(
        node=node,
        frame_valid=fv,
        xv=xv,
        rot=cs0,
        edge=edge,
        dist_m=dist,
        pair_valid=pair_valid,
        speed=speed[:, -1, :, 0],
        origin=origin,
        heading=head0,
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
