"""Inputs of the Trajectron++-style model: each agent's own history and its neighbours,
aggregated per edge type, in the agent's frame.

Frames and scales are GRIP's (:mod:`predictors.grip.features`, whose ``build_batch`` this
module reuses): origin at the agent's current position, x along its current heading,
positions over ``POS_SCALE_M``, speeds over ``SPEED_SCALE_MPS``. The model is therefore
invariant to rotating and translating the scene, and its outputs are rotated back.

Road-user *classes* (the node types of the original): ``vehicle`` (car, truck, bus,
motorcycle), ``bicycle``, ``pedestrian`` (:data:`CLASS_OF_KIND`). An *edge type* is an
ordered pair (own class, neighbour class), so there are ``NUM_CLASSES ** 2 = 9``.

Per agent ``i``, history frame ``t`` and neighbour class ``b`` the neighbours ``j`` of class
``b`` with both frames observed and ``|p_j(t) - p_i(t)| < radius[class_i, b]``
(:data:`EDGE_RADIUS_M`) are aggregated into ``FE = 6`` numbers: the *mean* over them of the
offset x, y and relative velocity x, y in ``i``'s current frame (GRIP's scaled pair geometry)
and of the proximity ``1 - d / radius``, plus ``log1p(count)``. The original sums the
neighbour states; the mean plus a log count carries the same information without inputs
that grow with the crowd (40 pedestrians wait at some crossings), which saturate an LSTM.
The aggregation has no parameters, so training computes it once per data set.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from predictors.base import KINDS, NUM_KINDS, TH
from predictors.grip.features import C_IN, build_batch

CLASSES: tuple[str, ...] = ("vehicle", "bicycle", "pedestrian")
NUM_CLASSES = len(CLASSES)
CLASS_OF_KIND = np.array(
    [CLASSES.index("pedestrian") if k == "pedestrian" else CLASSES.index("bicycle")
     if k == "bicycle" else CLASSES.index("vehicle") for k in KINDS],
    dtype=np.int64,
)  # fmt: skip
"""``(NUM_KINDS,)`` class index of every kind of :data:`~predictors.base.KINDS`."""

UNICYCLE_KINDS: tuple[str, ...] = ("car", "truck", "bus", "motorcycle", "bicycle")
"""Kinds decoded through unicycle dynamics; the others (pedestrians) through a single
integrator (their heading is weakly tied to where they go next at crossings)."""
IS_UNICYCLE = np.array([k in UNICYCLE_KINDS for k in KINDS], dtype=bool)

EDGE_RADIUS_M = np.array(
    [
        [30.0, 20.0, 20.0],  # vehicle sees vehicles, bicycles, pedestrians
        [20.0, 10.0, 10.0],  # bicycle
        [20.0, 10.0, 5.0],  # pedestrian
    ]
)
"""``(own class, neighbour class)`` attention radius, metres."""

FE = 6
"""Aggregated features per edge type and frame."""
NODE_IN = C_IN
"""Node features per history frame (GRIP's: position, velocity, heading sin/cos, speed,
validity, kind one-hot)."""


@dataclass(frozen=True)
class AgentInputs:
    """Model input of ``B`` padded scenes of ``N`` agents (numpy, float32 unless noted).

    Attributes:
        node: ``(B, N, TH, NODE_IN)`` own history in the agent frame (zero where unobserved).
        agg: ``(B, N, TH, NUM_CLASSES, FE)`` aggregated neighbours per neighbour class.
        edge_present: ``(B, N, NUM_CLASSES)`` bool, some neighbour of that class at some frame.
        cls: ``(B, N)`` int64 own class index.
        unicycle: ``(B, N)`` bool, decoded through unicycle dynamics.
        speed: ``(B, N)`` current speed, m/s.
        origin: ``(B, N, 2)`` world position of each agent frame, metres.
        heading: ``(B, N)`` world heading of each agent frame, radians.
        agent_ok: ``(B, N)`` bool, real agent with a finite observed window.
    """

    node: np.ndarray
    agg: np.ndarray
    edge_present: np.ndarray
    cls: np.ndarray
    unicycle: np.ndarray
    speed: np.ndarray
    origin: np.ndarray
    heading: np.ndarray
    agent_ok: np.ndarray


def agent_inputs(
    hist: np.ndarray, valid: np.ndarray, kind: np.ndarray, agent_mask: np.ndarray | None = None
) -> AgentInputs:
    """The :class:`AgentInputs` of ``B`` scenes.

    Args:
        hist: ``(B, N, TH, F)`` history (x, y, heading, speed), world frame.
        valid: ``(B, N, TH)`` bool frame observed.
        kind: ``(B, N)`` int kind index (clipped into range, as GRIP does).
        agent_mask: ``(B, N)`` bool real agents (default all).

    Agents whose observed window holds NaN/Inf are dropped (``agent_ok`` False) before any
    neighbour sees them.
    """
    b = build_batch(hist, valid, kind, agent_mask)
    kind_c = np.clip(np.asarray(kind, dtype=np.int64), 0, NUM_KINDS - 1)
    cls = CLASS_OF_KIND[kind_c]  # (B, N)
    node = b.node.numpy().transpose(0, 2, 1, 3)  # (B, N, TH, C)
    edge = b.edge.numpy()  # (5, B, TH, i, j)
    dist = b.dist_m.numpy()  # (B, TH, i, j)
    pair = b.pair_valid.numpy()
    bsz, n = cls.shape
    radius = EDGE_RADIUS_M[cls[:, :, None], cls[:, None, :]].astype(np.float32)  # (B, i, j)
    near = pair & (dist < radius[:, None])  # (B, TH, i, j)
    onehot = cls[:, None, None, :] == np.arange(NUM_CLASSES)[:, None, None, None, None]
    # (C, B, 1, 1, j) -> per class: (B, TH, i, j) masks
    w = (near[None] & onehot).astype(np.float32)  # (C, B, TH, i, j)
    count = w.sum(-1)  # (C, B, TH, i)
    prox = np.where(near, 1.0 - dist / radius[:, None], 0.0).astype(np.float32)
    feats = np.concatenate((edge[:4], prox[None]), 0)  # (5, B, TH, i, j)
    # (C, B, TH, i, j) x (5, B, TH, i, j) summed over j -> (C, 5, B, TH, i)
    sums = np.einsum("cbtij,fbtij->cfbti", w, feats, optimize=True)
    mean = sums / np.maximum(count, 1.0)[:, None]
    agg = np.empty((bsz, n, TH, NUM_CLASSES, FE), np.float32)
    agg[..., :5] = mean.transpose(2, 4, 3, 0, 1)
    agg[..., 5] = np.log1p(count).transpose(1, 3, 2, 0)
    return AgentInputs(
        node=np.ascontiguousarray(node),
        agg=agg,
        edge_present=(count > 0).any(2).transpose(1, 2, 0),
        cls=cls,
        unicycle=IS_UNICYCLE[kind_c],
        speed=b.speed.numpy(),
        origin=b.origin.numpy(),
        heading=b.heading.numpy(),
        agent_ok=b.agent_ok.numpy(),
    )


def to_local_np(world_xy: np.ndarray, origin: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """World positions ``(..., T, 2)`` into the agent frames ``origin (..., 2)``,
    ``heading (...)``."""
    d = world_xy - origin[..., None, :]
    c, s = np.cos(heading)[..., None], np.sin(heading)[..., None]
    return np.stack((c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]), -1)
