"""highway-env's road in predguard's world frame: frame conversion and the :class:`RoadMap`.

Frame: highway-env draws with the y axis pointing down the screen, so in its raw
coordinates a left turn is clockwise. predguard's world frame has y up and headings
counter-clockwise from +x, so we mirror the y axis: ``x_w = x``, ``y_w = -y``,
``heading_w = -heading``. Then the south approach (``o0``) lies at negative y, a vehicle
driving north has heading +pi/2 and its left turn (to the west, ``o1``) is counter-clockwise.
"""

from __future__ import annotations

import numpy as np
from highway_env.road.lane import AbstractLane, CircularLane
from highway_env.road.road import RoadNetwork

from scenarios.spec import Scenario
from sim.types import ConflictZone, RoadMap
from sim.worlds.highway.env import CORNER_OF_APPROACH, TURN_OFFSET

SAMPLE_STEP_M = 1.0
"""Spacing of the polyline points sampled along each lane, metres."""
CONFLICT_RADIUS_M = 3.0
"""Radius of a conflict zone: two 2 m wide vehicles on crossing 4 m lanes."""
_LETTER = {0: "S", 1: "W", 2: "N", 3: "E"}


def to_world_xy(xy: np.ndarray) -> np.ndarray:
    """highway-env ``(..., 2)`` positions to the world frame (mirror y)."""
    out = np.array(xy, dtype=np.float64, copy=True)
    out[..., 1] *= -1.0
    return out


def to_world_heading(heading: np.ndarray | float) -> np.ndarray:
    """highway-env headings to world-frame headings in ``(-pi, pi]``."""
    h = -np.asarray(heading, dtype=np.float64)
    return np.pi - np.mod(np.pi - h, 2.0 * np.pi)


def lane_polyline(lane: AbstractLane, step_m: float = SAMPLE_STEP_M) -> np.ndarray:
    """``(P, 2)`` world-frame centre line of ``lane`` (straight lanes: both ends and every 5 m)."""
    step = step_m if isinstance(lane, CircularLane) else 5.0 * step_m
    count = max(2, int(np.ceil(lane.length / step)) + 1)
    s = np.linspace(0.0, lane.length, count)
    return to_world_xy(np.array([lane.position(si, 0.0) for si in s]))


def arc_length(polyline: np.ndarray) -> np.ndarray:
    """``(P,)`` cumulative arc length of a ``(P, 2)`` polyline, metres."""
    seg = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def project_s(polyline: np.ndarray, point: np.ndarray) -> float:
    """Arc length along ``polyline`` of its point closest to ``point``, metres."""
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.maximum((ab**2).sum(1), 1e-12), 0, 1)
    foot = a + t[:, None] * ab
    i = int(np.argmin(np.linalg.norm(foot - point, axis=1)))
    return float(arc_length(polyline)[i] + t[i] * np.linalg.norm(ab[i]))


def _segment_intersections(p: np.ndarray, q: np.ndarray) -> list[np.ndarray]:
    """Points where polylines ``p (P, 2)`` and ``q (Q, 2)`` cross (proper crossings only)."""
    hits = []
    for i in range(len(p) - 1):
        a, r = p[i], p[i + 1] - p[i]
        for j in range(len(q) - 1):
            c, s = q[j], q[j + 1] - q[j]
            denom = r[0] * s[1] - r[1] * s[0]
            if abs(denom) < 1e-9:
                continue
            d = c - a
            t = (d[0] * s[1] - d[1] * s[0]) / denom
            u = (d[0] * r[1] - d[1] * r[0]) / denom
            if 0.0 <= t <= 1.0 and 0.0 <= u <= 1.0:
                hits.append(a + t * r)
    return hits


def _dedupe(points: list[np.ndarray], min_dist_m: float) -> list[np.ndarray]:
    kept: list[np.ndarray] = []
    for pt in points:
        if all(np.linalg.norm(pt - k) >= min_dist_m for k in kept):
            kept.append(pt)
    return kept


def conflict_zones(
    network: RoadNetwork, ego_corner: int, ego_exit: int, ego_route: np.ndarray
) -> tuple[ConflictZone, ...]:
    """Where the ego's movement crosses or merges with every other movement.

    A crossing is a point where the two paths through the junction intersect; a merge is
    the start of the exit lane when another movement leaves by the ego's exit.
    """
    ego_internal = lane_polyline(network.get_lane((f"ir{ego_corner}", f"il{ego_exit}", 0)))
    zones: list[ConflictZone] = []
    for corner in range(4):
        if corner == ego_corner:
            continue  # same approach: a leader or a diverging follower, not a crossing
        for offset in TURN_OFFSET.values():
            exit_corner = (corner + offset) % 4
            other = lane_polyline(network.get_lane((f"ir{corner}", f"il{exit_corner}", 0)))
            name = f"{_LETTER[corner]}->{_LETTER[exit_corner]}"
            if exit_corner == ego_exit:
                points = [other[-1]]  # merge onto the ego's exit lane
            else:
                points = _dedupe(_segment_intersections(ego_internal, other), 2.0)
            for pt in points:
                zones.append(
                    ConflictZone(
                        center=np.asarray(pt, dtype=np.float64),
                        radius_m=CONFLICT_RADIUS_M,
                        ego_s_m=project_s(ego_route, pt),
                        movement=name,
                    )
                )
    return tuple(sorted(zones, key=lambda z: z.ego_s_m))


def build_road_map(network: RoadNetwork, scenario: Scenario) -> RoadMap:
    """The :class:`RoadMap` of highway-env's intersection for ``scenario`` (world frame)."""
    lanes, lane_ids = [], []
    for _from, tos in network.graph.items():
        for _to, lane_list in tos.items():
            for k, lane in enumerate(lane_list):
                lanes.append(lane_polyline(lane))
                lane_ids.append(f"{_from}->{_to}_{k}")
    stop_lines = []
    for corner in range(4):
        lane = network.get_lane((f"o{corner}", f"ir{corner}", 0))
        half = lane.width_at(lane.length) / 2.0
        ends = [lane.position(lane.length, -half), lane.position(lane.length, half)]
        stop_lines.append(to_world_xy(np.array(ends)))
    ego = scenario.ego
    if ego.enabled:
        corner = CORNER_OF_APPROACH[ego.approach]
        exit_corner = (corner + TURN_OFFSET[ego.turn]) % 4
        keys = [
            (f"o{corner}", f"ir{corner}", 0),
            (f"ir{corner}", f"il{exit_corner}", 0),
            (f"il{exit_corner}", f"o{exit_corner}", 0),
        ]
        parts = [lane_polyline(network.get_lane(k)) for k in keys]
        route = np.concatenate([parts[0]] + [p[1:] for p in parts[1:]])
        stop_s = float(network.get_lane(keys[0]).length)
        zones = conflict_zones(network, corner, exit_corner, route)
    else:
        route, stop_s, zones = np.zeros((0, 2)), float("inf"), ()
    return RoadMap(
        lanes=tuple(lanes),
        lane_ids=tuple(lane_ids),
        crossings=(),
        stop_lines=np.stack(stop_lines),
        ego_route=route,
        ego_stop_s_m=stop_s,
        conflict_zones=zones,
        junction_center=np.zeros(2),
        radius_m=scenario.episode.radius_m,
        speed_limit_mps=scenario.network.speed_limit_mps,
    )
