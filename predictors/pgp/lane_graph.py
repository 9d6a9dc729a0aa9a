"""The lane graph of a SUMO network, for the PGP-style predictor.

Nodes are pieces of the vehicle lanes (every lane a vehicle may use, internal junction lanes
included; sidewalks, crossings and walking areas are not). A lane of length ``L`` is cut into
``ceil(L / node_length_m)`` equal pieces (``node_length_m`` = 20 m by default), each resampled at
``P`` = 20 evenly spaced poses, so a node holds "about 20 poses" about 1 m apart on the approach
lanes and denser on the short internal lanes.

Edges (directed, ``-1`` padded tables):

- ``succ (V, E_s)``: the next piece of the same lane, or for a lane's last piece the first
  piece of every lane it connects to. A connection through an internal lane leads to that
  internal lane (SUMO's ``via``), and the internal lane's own connection leads on, so a turn
  is ``incoming lane -> internal lane(s) -> outgoing lane``.
- ``lat (V, E_l)``: the lateral neighbours: pieces of the lanes to the left and right on the same
  edge whose arc-length intervals (as a fraction of the lane) overlap.

Poses are ``(x, y, cos h, sin h)`` in the network's frame (metres; the frame of the simulator's
world, which netconvert keeps for our generated networks, ``--offset.disable-normalization``).
The graph reads the ``.net.xml`` with sumolib and depends on nothing of predguard's.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from predictors.base import PredictorError

POSES_PER_NODE = 20
NODE_LENGTH_M = 20.0
MATCH_RADIUS_M = 2.5
MATCH_HEADING_RAD = math.radians(60.0)
# Vehicle classes that make a lane part of the graph (pedestrian-only lanes are left out).
VEHICLE_CLASSES = ("passenger", "truck", "bus", "motorcycle", "bicycle")


def resample(shape: np.ndarray, s0: float, s1: float, count: int) -> np.ndarray:
    """``count`` poses ``(x, y, cos h, sin h)`` evenly spaced on the polyline ``shape (M, 2)``
    between arc lengths ``s0`` and ``s1`` (metres); headings are the local segment's."""
    seg = np.diff(shape, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    keep = seg_len > 1e-9
    seg, seg_len = seg[keep], seg_len[keep]
    start = np.r_[0.0, np.cumsum(seg_len)[:-1]]
    base = shape[:-1][keep]
    s = np.linspace(s0, s1, count)
    i = np.clip(np.searchsorted(start, s, side="right") - 1, 0, len(seg) - 1)
    frac = ((s - start[i]) / seg_len[i])[:, None]
    xy = base[i] + frac * seg[i]
    unit = seg[i] / seg_len[i][:, None]
    return np.concatenate([xy, unit], axis=1).astype(np.float32)


@dataclass(frozen=True)
class LaneGraph:
    """A lane graph: nodes with their poses and the successor / lateral edge tables.

    Attributes:
        poses: ``(V, P, 4)`` float32 poses ``(x, y, cos h, sin h)`` along each node, in order
            of travel, network frame, metres.
        succ: ``(V, E_s)`` int64 successor nodes, ``-1`` padded.
        lat: ``(V, E_l)`` int64 lateral neighbours, ``-1`` padded.
        lane_ids: SUMO lane id of every node.
        source: where the graph came from (a net file path, or a description).
    """

    poses: np.ndarray
    succ: np.ndarray
    lat: np.ndarray
    lane_ids: tuple[str, ...]
    source: str = ""
    _tree: cKDTree = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        v = self.poses.shape[0]
        if self.poses.ndim != 3 or self.poses.shape[2] != 4 or v == 0:
            raise PredictorError(f"lane graph {self.source}: poses must be (V>0, P, 4)")
        for name in ("succ", "lat"):
            t = getattr(self, name)
            if t.ndim != 2 or t.shape[0] != v or (t.size and (t.min() < -1 or t.max() >= v)):
                raise PredictorError(f"lane graph {self.source}: {name} must index V = {v} nodes")
        object.__setattr__(self, "_tree", cKDTree(self.poses[:, :, :2].reshape(-1, 2)))

    @property
    def num_nodes(self) -> int:
        return int(self.poses.shape[0])

    @property
    def out_edges(self) -> np.ndarray:
        """``(V, E)`` every node's outgoing edges, successors first, then lateral; ``-1`` pad."""
        return np.concatenate([self.succ, self.lat], axis=1)

    def match(
        self,
        xy: np.ndarray,
        heading: np.ndarray | None,
        radius_m: float = MATCH_RADIUS_M,
        max_heading_rad: float = MATCH_HEADING_RAD,
    ) -> np.ndarray:
        """The node each position lies on, or ``-1`` (off the graph).

        Args:
            xy: ``(M, 2)`` positions, metres, network frame.
            heading: ``(M,)`` headings in radians, or None (NaN entries too) to match by
                distance alone.
            radius_m: farthest pose distance that still counts as on the lane.
            max_heading_rad: largest heading difference to the pose (when a heading is given).

        Returns:
            ``(M,)`` int64: the node of the nearest admissible pose (distance plus a heading
            penalty of 2 m per radian, so overlapping junction lanes resolve by direction).
        """
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        m = xy.shape[0]
        out = np.full(m, -1, dtype=np.int64)
        if m == 0:
            return out
        k = min(24, self._tree.n)
        dist, idx = self._tree.query(xy, k=k, distance_upper_bound=radius_m)
        dist, idx = dist.reshape(m, k), idx.reshape(m, k)
        found = np.isfinite(dist)
        flat = self.poses.reshape(-1, 4)
        safe = np.where(found, idx, 0)
        cost = np.where(found, dist, np.inf)
        if heading is not None:
            h = np.asarray(heading, dtype=np.float64).reshape(m)
            known = np.isfinite(h)
            c, s = np.cos(np.where(known, h, 0.0)), np.sin(np.where(known, h, 0.0))
            cos_d = flat[safe, 2] * c[:, None] + flat[safe, 3] * s[:, None]
            ang = np.arccos(np.clip(cos_d, -1.0, 1.0))
            bad = known[:, None] & (ang > max_heading_rad)
            cost = np.where(bad, np.inf, cost + np.where(known[:, None], 2.0 * ang, 0.0))
        best = np.argmin(cost, axis=1)
        ok = np.isfinite(cost[np.arange(m), best])
        out[ok] = safe[np.arange(m), best][ok] // self.poses.shape[1]
        return out

    def balls(self, max_nodes: int, max_hops: int) -> tuple[np.ndarray, np.ndarray]:
        """The local graph of every start node: the nodes within ``max_hops`` edges.

        Returns:
            ``nodes (V, max_nodes)`` int64: per start node, the nodes in breadth-first order
            (the start first), at most ``max_nodes``, ``-1`` padded;
            ``edges (V, max_nodes, E)`` int64: each local node's outgoing edges as *local*
            indices into its row of ``nodes`` (edges leaving the ball are ``-1``).
        """
        return _balls(self, max_nodes, max_hops)


def _balls(graph: LaneGraph, max_nodes: int, max_hops: int) -> tuple[np.ndarray, np.ndarray]:
    out = graph.out_edges
    v, e = out.shape
    nodes = np.full((v, max_nodes), -1, dtype=np.int64)
    edges = np.full((v, max_nodes, e), -1, dtype=np.int64)
    for start in range(v):
        order, depth = [start], {start: 0}
        queue = deque([start])
        while queue and len(order) < max_nodes:
            u = queue.popleft()
            if depth[u] >= max_hops:
                continue
            for w in out[u]:
                if w >= 0 and w not in depth and len(order) < max_nodes:
                    depth[int(w)] = depth[u] + 1
                    order.append(int(w))
                    queue.append(int(w))
        local = {g: i for i, g in enumerate(order)}
        nodes[start, : len(order)] = order
        for i, g in enumerate(order):
            edges[start, i] = [local.get(int(w), -1) if w >= 0 else -1 for w in out[g]]
    return nodes, edges


def _is_vehicle_lane(lane) -> bool:
    return any(lane.allows(c) for c in VEHICLE_CLASSES)


def _pad(rows: list[list[int]]) -> np.ndarray:
    width = max((len(r) for r in rows), default=0)
    table = np.full((len(rows), max(width, 1)), -1, dtype=np.int64)
    for i, r in enumerate(rows):
        table[i, : len(r)] = r
    return table


def build_lane_graph(
    net_file: Path | str, node_length_m: float = NODE_LENGTH_M, poses: int = POSES_PER_NODE
) -> LaneGraph:
    """The lane graph of a SUMO ``.net.xml`` (read with internal lanes).

    Raises:
        PredictorError: the file is missing or unreadable, or has no vehicle lane.
    """
    import sumolib

    path = Path(net_file)
    if not path.is_file():
        raise PredictorError(f"{path}: no such SUMO network file")
    try:
        net = sumolib.net.readNet(str(path), withInternal=True)
    except Exception as exc:  # sumolib raises bare SAX / value errors on a bad file
        raise PredictorError(f"{path}: cannot read the SUMO network ({exc})") from None
    lanes = [
        lane
        for edge in net.getEdges(withInternal=True)
        if edge.getFunction() in ("", "normal", "internal")
        for lane in edge.getLanes()
        if _is_vehicle_lane(lane)
    ]
    if not lanes:
        raise PredictorError(f"{path}: the network has no vehicle lane")
    pieces: dict[str, list[int]] = {}
    node_poses, lane_ids, spans = [], [], []
    for lane in lanes:
        shape = np.asarray(lane.getShape(), dtype=np.float64)[:, :2]
        length = float(np.hypot(*np.diff(shape, axis=0).T).sum())
        if length < 1e-6:
            continue
        count = max(1, math.ceil(length / node_length_m - 1e-9))
        ids = []
        for j in range(count):
            ids.append(len(node_poses))
            node_poses.append(resample(shape, length * j / count, length * (j + 1) / count, poses))
            lane_ids.append(lane.getID())
            spans.append((j / count, (j + 1) / count))
        pieces[lane.getID()] = ids
    succ: list[list[int]] = [[] for _ in node_poses]
    lat: list[list[int]] = [[] for _ in node_poses]
    for lane in lanes:
        ids = pieces.get(lane.getID())
        if not ids:
            continue
        for a, b in zip(ids[:-1], ids[1:], strict=True):
            succ[a].append(b)
        for conn in lane.getOutgoing():
            nxt = conn.getViaLaneID() or conn.getToLane().getID()
            if nxt in pieces and pieces[nxt][0] not in succ[ids[-1]]:
                succ[ids[-1]].append(pieces[nxt][0])
        edge_lanes = lane.getEdge().getLanes()
        idx = lane.getIndex()
        for other in (idx - 1, idx + 1):
            if 0 <= other < len(edge_lanes) and edge_lanes[other].getID() in pieces:
                for a in ids:
                    for b in pieces[edge_lanes[other].getID()]:
                        lo = max(spans[a][0], spans[b][0])
                        hi = min(spans[a][1], spans[b][1])
                        if hi - lo > 1e-6:
                            lat[a].append(b)
    return LaneGraph(
        poses=np.stack(node_poses),
        succ=_pad(succ),
        lat=_pad(lat),
        lane_ids=tuple(lane_ids),
        source=str(path),
    )


@lru_cache(maxsize=8)
def _cached(path: str, mtime_ns: int) -> LaneGraph:
    return build_lane_graph(path)


def load_lane_graph(net_file: Path | str) -> LaneGraph:
    """:func:`build_lane_graph` with the default sizes, cached per file path and mtime."""
    path = Path(net_file).resolve()
    if not path.is_file():
        raise PredictorError(f"{path}: no such SUMO network file")
    return _cached(str(path), path.stat().st_mtime_ns)
