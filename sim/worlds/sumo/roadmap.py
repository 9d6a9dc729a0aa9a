"""The :class:`RoadMap` of the studied junction, from the sumolib net.

- ``lanes``: every vehicle lane (not sidewalks) of a normal edge with a shape point within the
  radius of interest, plus the junction's internal vehicle lanes;
- ``crossings``: the junction's pedestrian crossings (centre lines);
- ``stop_lines``: a segment across the end of every incoming vehicle lane, lane-width long;
- ``ego_route``: incoming lane + internal lane(s) + outgoing lane of the ego movement;
  ``ego_stop_s_m`` is the incoming lane's length (its end is the stop line). On ``file``
  networks the whole route instead (upstream lanes from the ego's start, the movement, the
  exit: :mod:`sim.worlds.sumo.egoplan`), ``ego_stop_s_m`` the stop line's arc length on it;
- ``conflict_zones``: where the ego's path crosses the internal lanes of movements from the
  other approaches (geometric intersection; merges into the ego's exit lane count, at the
  junction exit) and where it crosses a pedestrian crossing. A zone's radius is half the sum of
  the two widths (vehicle: ego lane + foe lane; crossing: ego lane + crossing width).
"""

from __future__ import annotations

import numpy as np

from sim.types import MANEUVER_INDEX, ConflictZone, RoadMap
from sim.worlds.sumo.topology import JunctionTopology

VEHICLE_CLASSES = ("passenger", "bicycle", "bus", "truck", "motorcycle")
ZONE_MERGE_M = 1.0


def lane_shape(topo: JunctionTopology, lane_id: str) -> np.ndarray:
    """``(P, 2)`` centre line of a lane."""
    return np.asarray(topo.net.getLane(lane_id).getShape(), dtype=float)[:, :2]


def concat(shapes: list[np.ndarray]) -> np.ndarray:
    """Join polylines, dropping repeated joint points."""
    pts = np.concatenate(shapes, axis=0)
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-6
    return pts[keep]


def arc_length(poly: np.ndarray) -> np.ndarray:
    """``(P,)`` cumulative arc length of a polyline, metres."""
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def intersections(p: np.ndarray, q: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """Crossing points of polylines ``p`` and ``q`` as ``[(point (2,), s along p), ...]``."""
    a0, a1 = p[:-1, None, :], p[1:, None, :]
    b0, b1 = q[None, :-1, :], q[None, 1:, :]
    da, db = a1 - a0, b1 - b0
    denom = da[..., 0] * db[..., 1] - da[..., 1] * db[..., 0]
    diff = b0 - a0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (diff[..., 0] * db[..., 1] - diff[..., 1] * db[..., 0]) / denom
        u = (diff[..., 0] * da[..., 1] - diff[..., 1] * da[..., 0]) / denom
    hit = (np.abs(denom) > 1e-12) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    s_p = arc_length(p)
    out = []
    for i, j in zip(*np.nonzero(hit), strict=True):
        point = p[i] + t[i, j] * (p[i + 1] - p[i])
        out.append((point, float(s_p[i] + t[i, j] * np.linalg.norm(p[i + 1] - p[i]))))
    return out


def _is_vehicle_lane(lane) -> bool:
    return any(lane.allows(c) for c in VEHICLE_CLASSES)


def _movement_name(in_edge: str, out_edge: str, generated: bool) -> str:
    if generated:
        return f"{in_edge.split('_')[0]}->{out_edge.split('_')[0]}"
    return f"{in_edge}->{out_edge}"


def junction_crossings(topo: JunctionTopology) -> list[tuple[str, np.ndarray, float]]:
    """``[(lane id, centre line, width_m)]`` of the junction's pedestrian crossings."""
    prefix = f":{topo.junction_id}_"
    out = []
    for edge in topo.net.getEdges(withInternal=True):
        if edge.getFunction() == "crossing" and edge.getID().startswith(prefix):
            lane = edge.getLanes()[0]
            out.append((lane.getID(), lane_shape(topo, lane.getID()), lane.getWidth()))
    return out


def _conflict_zones(
    topo: JunctionTopology,
    ego_lanes: tuple[str, ...],
    route: np.ndarray,
    generated: bool,
    s_start: float | None = None,
) -> tuple[ConflictZone, ...]:
    net = topo.net
    ego_in = net.getLane(ego_lanes[0]).getEdge().getID()
    ego_w = net.getLane(ego_lanes[0]).getWidth()
    if s_start is None:
        s_start = float(arc_length(lane_shape(topo, ego_lanes[0]))[-1])
    inner_ids = ego_lanes[1:-1]
    ego_inner = concat([lane_shape(topo, lid) for lid in inner_ids]) if inner_ids else None
    zones: list[ConflictZone] = []

    def add(center: np.ndarray, radius: float, s: float, name: str) -> None:
        for z in zones:
            if z.movement == name and np.linalg.norm(z.center - center) < ZONE_MERGE_M:
                return
        zones.append(ConflictZone(center=center, radius_m=radius, ego_s_m=s, movement=name))

    for m in topo.movements:
        if m.in_edge == ego_in or ego_inner is None or len(m.lane_ids) <= 2:
            continue
        name = _movement_name(m.in_edge, m.out_edge, generated)
        foe = concat([lane_shape(topo, lid) for lid in m.lane_ids[1:-1]])
        radius = 0.5 * (ego_w + net.getLane(m.lane_ids[0]).getWidth())
        for point, s in intersections(ego_inner, foe):
            add(point, radius, s_start + s, name)
        if m.lane_ids[-1] == ego_lanes[-1]:  # merging into the ego's exit lane
            add(ego_inner[-1].copy(), radius, s_start + float(arc_length(ego_inner)[-1]), name)
    for lane_id, shape, width in junction_crossings(topo):
        for point, s in intersections(route, shape):
            add(point, 0.5 * (ego_w + width), s, f"crossing {lane_id}")
    return tuple(sorted(zones, key=lambda z: z.ego_s_m))


def build_road_map(
    topo: JunctionTopology,
    ego_lanes: tuple[str, ...] | None,
    radius_m: float,
    speed_limit_mps: float | None = None,
    generated: bool = True,
    ego_path: tuple[str, ...] | None = None,
    ego_stop_s_m: float | None = None,
) -> RoadMap:
    """The road map around ``topo``'s junction (see the module docstring).

    ``ego_lanes`` is the ego's movement (incoming lane, internal lanes, outgoing lane). On file
    networks ``ego_path`` is every lane of its route (upstream edges and the exit included) and
    ``ego_stop_s_m`` the stop line's arc length along it; ``ego_route`` is then that path.
    """
    net = topo.net
    centre = topo.centre
    lanes: list[np.ndarray] = []
    lane_ids: list[str] = []
    widths: list[float] = []
    prefix = f":{topo.junction_id}_"
    for edge in net.getEdges(withInternal=True):
        internal = edge.getFunction() == "internal"
        if edge.getFunction() not in ("", "internal"):
            continue
        if internal and not edge.getID().startswith(prefix):
            continue
        for lane in edge.getLanes():
            if not _is_vehicle_lane(lane):
                continue
            shape = lane_shape(topo, lane.getID())
            if internal or np.min(np.linalg.norm(shape - centre, axis=1)) <= radius_m:
                lanes.append(shape)
                lane_ids.append(lane.getID())
                widths.append(float(lane.getWidth()))
    stop_lines = []
    for in_edge in topo.incoming_edges():
        for lane in net.getEdge(in_edge).getLanes():
            if not _is_vehicle_lane(lane):
                continue
            shape = lane_shape(topo, lane.getID())
            d = shape[-1] - shape[-2]
            d = d / max(float(np.linalg.norm(d)), 1e-9)
            normal = np.array([-d[1], d[0]]) * lane.getWidth() / 2.0
            stop_lines.append([shape[-1] - normal, shape[-1] + normal])
    crossings = tuple(shape for _, shape, _ in junction_crossings(topo))
    if ego_lanes and ego_path:
        route = concat([lane_shape(topo, lid) for lid in ego_path])
        stop_s = float(ego_stop_s_m)
        zones = _conflict_zones(topo, ego_lanes, route, generated, s_start=stop_s)
        limit = speed_limit_mps or net.getLane(ego_lanes[0]).getSpeed()
    elif ego_lanes:
        route = concat([lane_shape(topo, lid) for lid in ego_lanes])
        stop_s = float(arc_length(lane_shape(topo, ego_lanes[0]))[-1])
        zones = _conflict_zones(topo, ego_lanes, route, generated)
        limit = speed_limit_mps or net.getLane(ego_lanes[0]).getSpeed()
    else:
        route, stop_s, zones = np.zeros((0, 2)), float("inf"), ()
        limit = speed_limit_mps or 13.89
    return RoadMap(
        lanes=tuple(lanes),
        lane_ids=tuple(lane_ids),
        crossings=crossings,
        stop_lines=np.asarray(stop_lines, dtype=float).reshape(-1, 2, 2),
        ego_route=route,
        ego_stop_s_m=stop_s,
        conflict_zones=zones,
        junction_center=centre,
        radius_m=radius_m,
        speed_limit_mps=float(limit),
        lane_widths=tuple(widths),
        lane_paths=tuple(m.lane_ids for m in topo.movements),
        lane_path_maneuvers=tuple(MANEUVER_INDEX[m.label] for m in topo.movements),
    )
