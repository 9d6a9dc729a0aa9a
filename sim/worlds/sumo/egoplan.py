"""The ego's route on a ``file`` network: approach, movement, lanes, start and exit.

- **Approaches.** Every incoming edge of the junction that has a movement a passenger car may
  drive (incoming, internal and outgoing lanes all allow ``passenger``) belongs to the compass
  approach nearest to where its traffic comes from: travelling north (last shape segment's
  bearing within 45 degrees of +y) is the ``south`` approach, and so on. Bicycle-only and
  pedestrian edges never resolve to an approach.
- **Movement.** Among the approach's car movements with the requested maneuver
  (:func:`sim.worlds.sumo.topology.classify`: straight, left, right, U-turn apart), the one
  whose turning angle is closest to the maneuver's ideal (0, +90, -90, 180 degrees); its lane
  is the leftmost car lane for left turns and U-turns, the rightmost otherwise. A movement
  that does not exist is a :class:`SimError` listing the approaches and maneuvers that do.
- **Start.** The ego cannot change lanes (lane-change mode 0), so its start lies on the chain
  of lanes that feed the movement's lane without a lane change, walked upstream over as many
  edges as needed (at each junction the feeding car lane of the straightest connection; no
  U-turns, no edge twice). Distances are along the drawn lane shapes, metres. The start is
  ``start_offset_m`` before the stop line. When the scenario leaves ``ego.start_offset_m``
  at its default and the network has less road than that, the ego starts at the upstream end
  of the chain instead (:data:`EGO_MIN_OFFSET_M` at least); an explicit offset longer than the
  road is a SimError naming the road's length.
- **Route.** Upstream of the junction, the edges of the lane chain; beyond the junction it
  follows the straightest car connections until it is :data:`EXIT_INSIDE_RADIUS_M` inside
  the radius of interest (at least :data:`EXIT_PAST_JUNCTION_M` past the junction's exit; or
  to a dead end), and the ego leaves the simulation there (``arrival_pos_m``; SumoWorld removes it):
  further on it would close in on road users beyond the radius, which the snapshot does not
  show (a bicycle 5 m outside it was rear-ended at 10 m/s). The edges from the movement's
  outgoing edge to that exit come from SUMO's router (``sumolib`` ``getShortestPath`` for the
  ego's vClass).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import sumolib

from sim.errors import SimError
from sim.worlds.sumo.topology import (
    APPROACH_TRAVEL,
    IDEAL_ANGLE_DEG,
    JunctionTopology,
    Movement,
    turning_angle,
)

EGO_VCLASS = "passenger"
EXIT_INSIDE_RADIUS_M = 20.0
"""How far inside the radius of interest the ego's route ends, metres: about its stopping
distance from 10 m/s (0.5 s reaction, 4 m/s^2), so what it could hit is still observed."""
EXIT_PAST_JUNCTION_M = 10.0
"""The ego's route ends at least this far past the start of the junction's outgoing lane, m."""
EGO_MIN_OFFSET_M = 10.0
"""The smallest start offset the default falls back to, metres (the spec's lower bound)."""
START_MARGIN_M = 6.0
"""Road kept behind the ego's nominal front at the upstream end: its length and a gap, m."""
MANEUVER_ORDER = ("straight", "left", "right", "uturn")


def drawn_length(lane: sumolib.net.lane.Lane) -> float:
    """Length of a lane's drawn shape, metres (may differ from its declared length)."""
    shape = np.asarray(lane.getShape(), dtype=float)[:, :2]
    return float(np.linalg.norm(np.diff(shape, axis=0), axis=1).sum())


@dataclass(frozen=True)
class EgoPlan:
    """Where the ego drives on a file network."""

    edges: tuple[str, ...]
    """The route, start edge to exit edge."""
    lane_path: tuple[str, ...]
    """Every lane the ego drives on, internal lanes included, start lane first."""
    movement: Movement
    """The movement through the studied junction."""
    start_lane: str
    start_lane_index: int
    depart_pos_m: float
    """Front position on ``start_lane`` in SUMO's lane coordinates (declared length), m."""
    stop_s_m: float
    """Arc length of the stop line along ``lane_path``'s drawn shapes, metres."""
    start_offset_m: float
    """The offset actually used (drawn metres before the stop line)."""
    arrival_pos_m: float
    """Where on the exit edge the ego leaves the simulation (SUMO's lane metres)."""


def _allows(net: sumolib.net.Net, lane_ids: tuple[str, ...], vclass: str) -> bool:
    return all(net.getLane(lid).allows(vclass) for lid in lane_ids)


def approach_of_edge(topo: JunctionTopology, in_edge: str) -> str:
    """The compass approach an incoming edge belongs to (see the module docstring)."""
    d = topo.travel_direction(in_edge)
    return max(APPROACH_TRAVEL, key=lambda a: float(d @ np.asarray(APPROACH_TRAVEL[a])))


def car_movements(topo: JunctionTopology, vclass: str = EGO_VCLASS) -> list[Movement]:
    """The junction's movements whose every lane allows ``vclass``."""
    return [m for m in topo.movements if _allows(topo.net, m.lane_ids, vclass)]


def available(topo: JunctionTopology, vclass: str = EGO_VCLASS) -> dict[str, list[str]]:
    """``approach -> maneuvers`` a ``vclass`` vehicle can drive, in compass order."""
    out: dict[str, set[str]] = {}
    for m in car_movements(topo, vclass):
        out.setdefault(approach_of_edge(topo, m.in_edge), set()).add(m.maneuver)
    order = [a for a in ("south", "east", "north", "west") if a in out]
    return {a: [t for t in MANEUVER_ORDER if t in out[a]] for a in order}


def describe_available(topo: JunctionTopology, vclass: str = EGO_VCLASS) -> str:
    """``south: straight, left; east: right`` (``none`` when the junction has no movement)."""
    have = available(topo, vclass)
    return "; ".join(f"{a}: {', '.join(ts)}" for a, ts in have.items()) or "none"


def _ranked_lanes(topo: JunctionTopology, m: Movement, maneuver: str, vclass: str) -> list:
    """Car movements of ``m``'s edge pair, preferred lane first."""
    same = [
        c
        for c in car_movements(topo, vclass)
        if c.in_edge == m.in_edge and c.out_edge == m.out_edge and c.maneuver == m.maneuver
    ]
    index = {c: topo.net.getLane(c.lane_ids[0]).getIndex() for c in same}
    leftmost = maneuver in ("left", "uturn")
    return sorted(same, key=lambda c: -index[c] if leftmost else index[c])


def _feeders(net: sumolib.net.Net, lane, vclass: str, seen: set[str]) -> list:
    """``[(angle, from_lane, via lane ids)]`` car connections into ``lane`` from a normal edge
    not yet visited, straightest first (U-turns left out)."""
    out = []
    for edge in lane.getEdge().getIncoming():
        if edge.getFunction() != "" or edge.getID() in seen:
            continue
        for conn in edge.getConnections(lane.getEdge()):
            if conn.getToLane() is not lane or conn.getDirection() == "t":
                continue
            src = conn.getFromLane()
            if not src.allows(vclass):
                continue
            via = []
            vid = conn.getViaLaneID()
            while vid:
                via_lane = net.getLane(vid)
                if not via_lane.allows(vclass):
                    break
                via.append(vid)
                nxt = via_lane.getOutgoing()
                vid = nxt[0].getViaLaneID() if nxt else ""
            out.append((abs(turning_angle(net, conn)), src, tuple(via)))
    return sorted(out, key=lambda t: t[0])


def _upstream(
    net: sumolib.net.Net, first_lane, need_m: float, vclass: str
) -> tuple[list, list[str], float]:
    """Walk upstream from ``first_lane`` until ``need_m`` drawn metres lie before its end.

    Returns ``(lanes, lane_path, length)``: the normal lanes start lane first (``first_lane``
    last), every lane id in driving order, and the drawn length covered (normal lanes and the
    internal lanes between them)."""
    lanes, path = [first_lane], [first_lane.getID()]
    total = drawn_length(first_lane)
    seen = {first_lane.getEdge().getID()}
    while total < need_m:
        feeders = _feeders(net, lanes[0], vclass, seen)
        if not feeders:
            break
        _, src, via = feeders[0]
        seen.add(src.getEdge().getID())
        total += drawn_length(src) + sum(drawn_length(net.getLane(v)) for v in via)
        lanes.insert(0, src)
        path[:0] = [src.getID(), *via]
    return lanes, path, total


def _downstream(
    net: sumolib.net.Net, out_lane, vclass: str, centre: np.ndarray, reach_m: float
) -> tuple[str, list[str], float]:
    """Where the ego leaves: ``(exit edge, lanes after out_lane, arrival position)``.

    Follows the straightest car connections from ``out_lane`` until a lane's shape gets
    ``reach_m`` from ``centre`` (or a dead end); the arrival position is that point's position
    on the exit lane (SUMO's lane metres), or its end."""
    lane, path = out_lane, []
    seen = {out_lane.getEdge().getID()}
    while True:
        shape = np.asarray(lane.getShape(), dtype=float)[:, :2]
        seg = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(shape, axis=0), axis=1))])
        s = np.arange(0.0, seg[-1] + 0.25, 0.25)  # the polyline sampled every 0.25 m
        pts = np.stack([np.interp(s, seg, shape[:, 0]), np.interp(s, seg, shape[:, 1])], axis=1)
        far = np.flatnonzero(np.linalg.norm(pts - centre, axis=1) >= reach_m)
        if far.size:
            pos = s[far[0]] * lane.getLength() / max(seg[-1], 1e-9)
            return lane.getEdge().getID(), path, min(max(pos, 1.0), lane.getLength())
        best = None
        for conn in lane.getOutgoing():
            dst = conn.getToLane()
            if conn.getDirection() == "t" or not dst.allows(vclass):
                continue
            if dst.getEdge().getFunction() != "" or dst.getEdge().getID() in seen:
                continue
            angle = abs(turning_angle(net, conn))
            if best is None or angle < best[0]:
                best = (angle, conn)
        if best is None:
            return lane.getEdge().getID(), path, lane.getLength()
        conn = best[1]
        vid = conn.getViaLaneID()
        while vid:
            path.append(vid)
            nxt = net.getLane(vid).getOutgoing()
            vid = nxt[0].getViaLaneID() if nxt else ""
        lane = conn.getToLane()
        seen.add(lane.getEdge().getID())
        path.append(lane.getID())


def exit_point(
    topo: JunctionTopology, out_lane_id: str, radius_m: float, vclass: str = EGO_VCLASS
) -> tuple[str, list[str], float]:
    """Where an ego whose movement ends on ``out_lane_id`` leaves the simulation:
    ``(exit edge, lanes after out_lane_id, arrival position in SUMO's lane metres)``,
    :data:`EXIT_INSIDE_RADIUS_M` inside ``radius_m`` (metres from the junction centre) and at
    least :data:`EXIT_PAST_JUNCTION_M` past the junction's exit (see the module docstring)."""
    net = topo.net
    exit_start = np.asarray(net.getLane(out_lane_id).getShape(), dtype=float)[0, :2]
    past = float(np.linalg.norm(exit_start - topo.centre)) + EXIT_PAST_JUNCTION_M
    reach = max(radius_m - EXIT_INSIDE_RADIUS_M, past)
    return _downstream(net, net.getLane(out_lane_id), vclass, topo.centre, reach)


def _route(net: sumolib.net.Net, src: str, dst: str, vclass: str) -> list[str]:
    if src == dst:
        return [src]
    found, _ = net.getShortestPath(net.getEdge(src), net.getEdge(dst), vClass=vclass)
    if not found:
        raise SimError(f"SUMO's router finds no {vclass} route from edge {src!r} to {dst!r}")
    return [e.getID() for e in found]


def plan_ego(
    topo: JunctionTopology,
    approach: str,
    maneuver: str,
    start_offset_m: float,
    offset_explicit: bool,
    radius_m: float = 70.0,
    vclass: str = EGO_VCLASS,
) -> EgoPlan:
    """The ego's route for ``approach`` and ``maneuver`` (see the module docstring).

    Raises:
        SimError: no such movement for ``vclass`` (lists the ones that exist), or an explicit
            ``start_offset_m`` longer than the road that leads to the stop line.
    """
    net = topo.net
    cands = [
        m
        for m in car_movements(topo, vclass)
        if m.maneuver == maneuver and approach_of_edge(topo, m.in_edge) == approach
    ]
    if not cands:
        raise SimError(
            f"ego: no {maneuver!r} movement for a {vclass} car from approach {approach!r} at "
            f"junction {topo.junction_id!r}; movements that exist: {describe_available(topo)}"
        )
    ideal = IDEAL_ANGLE_DEG[maneuver]
    best = min(cands, key=lambda m: abs(((m.angle_deg - ideal + 180.0) % 360.0) - 180.0))
    need = start_offset_m + START_MARGIN_M
    tried = []
    for m in _ranked_lanes(topo, best, maneuver, vclass):
        lanes, path, length = _upstream(net, net.getLane(m.lane_ids[0]), need, vclass)
        tried.append((length, m, lanes, path))
        if length >= need:
            break
    length, m, lanes, path = max(tried, key=lambda t: t[0])
    offset = start_offset_m
    if length < need:
        room = length - START_MARGIN_M
        if offset_explicit or room < EGO_MIN_OFFSET_M:
            raise SimError(
                f"ego.start_offset_m = {start_offset_m:g}: only {length:.1f} m of {vclass} road "
                f"lead to the stop line of {m.lane_ids[0]} (the ego needs its offset plus "
                f"{START_MARGIN_M:g} m); set ego.start_offset_m <= {max(room, 0.0):.1f}"
            )
        offset = math.floor(room * 10.0) / 10.0
    # the start point: ``offset`` drawn metres before the end of the movement's lane
    back = offset
    start = lanes[-1]
    for i in range(len(lanes) - 1, -1, -1):
        start = lanes[i]
        seg = drawn_length(start)
        if back <= seg or i == 0:
            break
        back -= seg
        # internal lanes between lanes[i-1] and lanes[i]
        j = path.index(start.getID())
        k = path.index(lanes[i - 1].getID())
        back -= sum(drawn_length(net.getLane(v)) for v in path[k + 1 : j])
        back = max(back, 0.0)
    drawn = drawn_length(start)
    factor = start.getLength() / max(drawn, 1e-9)
    depart = (drawn - back) * factor
    start_at = path.index(start.getID())
    lane_path = path[start_at:]
    stop_s = sum(drawn_length(net.getLane(lid)) for lid in lane_path)
    exit_edge, down, arrival = exit_point(topo, m.lane_ids[-1], radius_m, vclass)
    # upstream: the lane chain's own edges (a router could pick edges the lane chain misses)
    up_edges = [ln.getEdge().getID() for ln in lanes[lanes.index(start) :]]
    down_edges = _route(net, m.out_edge, exit_edge, vclass)
    return EgoPlan(
        edges=tuple(up_edges + down_edges),
        lane_path=tuple(lane_path + list(m.lane_ids[1:]) + down),
        movement=m,
        start_lane=start.getID(),
        start_lane_index=start.getIndex(),
        depart_pos_m=float(depart),
        stop_s_m=float(stop_s),
        start_offset_m=float(offset),
        arrival_pos_m=float(arrival),
    )
