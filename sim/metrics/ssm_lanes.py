"""Lane-based conflict geometry of two movements through a junction, as SUMO's SSM device
computes it (``MSDevice_SSM::classifyEncounter`` on ``MSLink`` crossing data), for
:mod:`sim.metrics.ssm` on backends with a lane graph (``RoadMap.lane_paths``; SUMO).

A *lane path* is one lane-level way through the junction: incoming lane, internal lane(s),
outgoing lane (ids of ``RoadMap.lanes``). Arc length ``s`` along a path starts at the start of
its incoming lane; a vehicle's front is at ``offset(lane) + position on lane``.

**Crossing** (different internal lanes, different outgoing lanes), after SUMO:

- the crossing position of one of my internal lanes with a foe internal lane
  (``MSLink::setRequestInformation``): the last intersection of the two centre lines along
  mine, minus half the *conflict size* ``foe lane width * (2 / max(sin(angle), 0.2) - 1)``
  (``angle`` between the lanes at their intersections; at most my lane's length), at least 0;
  for the second part of a movement split by an internal junction (an internal lane after an
  internal lane) it is 0: SUMO puts such conflicts at the internal junction, the waiting point
  (``CONFLICT_STOP_AT_INTERNAL_JUNCTION``);
- my entry distance from the junction entry (``MSLink::getLengthsBeforeCrossing``): the
  lengths of my internal lanes before the first one that crosses the foe lane, plus that
  crossing position, plus ``(foe lane width - foe vehicle width) / 2``; the foe lane is the
  first internal lane of the foe's movement that any of mine crosses;
- the conflict area is the other vehicle's width long (exit = entry + that + own length).

**Merging** (different internal lanes into the same outgoing lane): the conflict point is the
start of the common outgoing lane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.geometry.route import segment_intersections
from sim.types import RoadMap

LanePath = tuple[str, ...]


@dataclass(frozen=True)
class LaneConflict:
    """Where two lane paths meet: ``kind`` ``"cross"`` or ``"merge"``; ``ego_s``/``foe_s``:
    arc length along each path where its front enters the conflict area, metres."""

    kind: str
    ego_s: float
    foe_s: float


def _positions(shape: np.ndarray, hits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Arc lengths ``(M,)`` and segment indices ``(M,)`` of ``hits`` (segment, fraction)."""
    seg_len = np.linalg.norm(np.diff(shape, axis=0), axis=1)
    start = np.concatenate([[0.0], np.cumsum(seg_len)])
    seg = hits[:, 0].astype(int)
    return start[seg] + hits[:, 1] * seg_len[seg], seg


def _heading_at(shape: np.ndarray, seg: int) -> float:
    d = shape[seg + 1] - shape[seg]
    return math.atan2(d[1], d[0])


@dataclass
class LaneGraph:
    """Lane shapes, widths and junction lane paths of a road map (see the module docstring)."""

    shapes: dict[str, np.ndarray]
    widths: dict[str, float]
    paths: tuple[LanePath, ...]
    maneuvers: tuple[int, ...]
    _cache: dict = field(default_factory=dict)  # conflict of each pair of paths
    _lengths: dict[str, float] = field(default_factory=dict)

    @classmethod
    def of(cls, road_map: RoadMap) -> LaneGraph | None:
        """The lane graph of ``road_map``; ``None`` when it has none (e.g. highway-env)."""
        if not road_map.lane_paths or len(road_map.lane_widths) != len(road_map.lanes):
            return None
        shapes = dict(zip(road_map.lane_ids, road_map.lanes, strict=True))
        widths = dict(zip(road_map.lane_ids, road_map.lane_widths, strict=True))
        keep = [
            (p, m)
            for p, m in zip(road_map.lane_paths, road_map.lane_path_maneuvers, strict=True)
            if len(p) >= 3 and all(lane in shapes for lane in p)
        ]
        if not keep:
            return None
        return cls(shapes, widths, tuple(p for p, _ in keep), tuple(m for _, m in keep))

    def length(self, lane: str) -> float:
        """Length of ``lane``'s shape, metres (computed once per lane: asked for every
        vehicle and step)."""
        if not self._lengths:
            self._lengths = {
                name: float(np.sum(np.linalg.norm(np.diff(shape, axis=0), axis=1)))
                for name, shape in self.shapes.items()
            }
        return self._lengths[lane]

    def offset(self, path: LanePath, lane: str) -> float:
        """Arc length of the start of ``lane`` along ``path``."""
        i = path.index(lane)
        return float(sum(self.length(x) for x in path[:i]))

    def lane_at(self, path: LanePath, s: float) -> str:
        """The lane of ``path`` at arc length ``s`` (the last one beyond its end)."""
        for lane in path[:-1]:
            s -= self.length(lane)
            if s < 0:
                return lane
        return path[-1]

    def resolve(self, lane: str, maneuver: int, previous: LanePath | None) -> LanePath | None:
        """The path a vehicle on ``lane`` follows: ``previous`` while it still contains the
        lane, else the path through the lane (from an incoming lane: the one making the
        vehicle's ``maneuver``); ``None`` when no path fits."""
        if previous is not None and lane in previous:
            return previous
        found = [p for p in self.paths if lane in p[1:-1]]
        if found:
            return found[0]
        for end in (0, -1):
            cands = [
                p
                for p, m in zip(self.paths, self.maneuvers, strict=True)
                if p[end] == lane and (m == maneuver or maneuver < 0)
            ]
            if cands:
                return cands[0]
        return None

    def _crossing_pos(self, lane: str, foe_lane: str, second_part: bool) -> float | None:
        """SUMO's position of ``foe_lane``'s crossing along ``lane`` (lane metres), or None."""
        a, b = self.shapes[lane], self.shapes[foe_lane]
        ha, hb = segment_intersections(a, b)  # (M, 2): segment index, fraction along it
        if ha.shape[0] == 0:
            return None
        if second_part:
            return 0.0
        pos_a, seg_a = _positions(a, ha)
        pos_b, seg_b = _positions(b, hb)
        ia, ib = int(np.argmax(pos_a)), int(np.argmax(pos_b))  # SUMO takes the last of each
        diff = abs(_heading_at(a, int(seg_a[ia])) - _heading_at(b, int(seg_b[ib]))) % (2 * math.pi)
        diff = min(diff, 2 * math.pi - diff)
        factor = 2.0 / max(math.sin(diff), 0.2) - 1.0
        size = min(self.widths[foe_lane] * factor, self.length(lane))
        return max(0.0, float(pos_a[ia]) - 0.5 * size)

    def _entry_after_junction_entry(
        self, mine: LanePath, theirs: LanePath, foe_width_m: float
    ) -> float | None:
        """My entry distance from my junction entry to the conflict with ``theirs``."""
        inner, foe_inner = mine[1:-1], theirs[1:-1]
        for foe_lane in foe_inner:
            total = 0.0
            for i, lane in enumerate(inner):
                pos = self._crossing_pos(lane, foe_lane, second_part=i > 0)
                if pos is not None:
                    return total + pos + 0.5 * (self.widths[foe_lane] - foe_width_m)
                total += self.length(lane)
        return None

    def conflict(
        self, ego: LanePath, foe: LanePath, ego_width_m: float, foe_width_m: float
    ) -> LaneConflict | None:
        """The conflict of the two paths (see the module docstring); ``None`` when they do not
        meet inside the junction (same movement, diverging from one incoming lane, or
        disjoint)."""
        key = (ego, foe, ego_width_m, foe_width_m)
        if key in self._cache:
            return self._cache[key]
        out = None
        if ego[1] != foe[1] and ego[-1] == foe[-1]:
            out = LaneConflict("merge", self.offset(ego, ego[-1]), self.offset(foe, foe[-1]))
        elif ego[1] != foe[1] and ego[0] != foe[0]:  # from one lane: diverging, no foe links
            de = self._entry_after_junction_entry(ego, foe, foe_width_m)
            df = self._entry_after_junction_entry(foe, ego, ego_width_m)
            if de is not None and df is not None:
                out = LaneConflict("cross", self.length(ego[0]) + de, self.length(foe[0]) + df)
        self._cache[key] = out
        return out
