"""What the studied junction looks like to the rest of the SUMO backend (read with sumolib).

- incoming and outgoing normal edges of the junction that carry vehicles;
- the maneuver of every (incoming edge, outgoing edge) movement, from netconvert's connection
  direction (``s`` straight, ``l``/``L``/``t`` left, ``r``/``R`` right; a turnaround counts as
  left in right-hand traffic);
- each movement's lane path through the junction (incoming lane, internal lanes, outgoing lane)
  for the ego route and the conflict zones;
- the approach heading of each incoming edge, to pick the edge that best matches an ego
  approach on ``file`` networks (see :meth:`JunctionTopology.edge_for_approach`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sumolib

from sim.errors import SimError
from sim.types import MANEUVER_INDEX

DIRECTION_TO_MANEUVER = {
    "s": "straight",
    "l": "left",
    "L": "left",
    "t": "left",
    "r": "right",
    "R": "right",
}
# Direction (unit vector of travel) of a vehicle arriving from each approach.
APPROACH_TRAVEL = {
    "south": (0.0, 1.0),
    "north": (0.0, -1.0),
    "east": (-1.0, 0.0),
    "west": (1.0, 0.0),
}


@dataclass(frozen=True)
class Movement:
    """One lane-level way through the junction."""

    in_edge: str
    out_edge: str
    maneuver: str
    lane_ids: tuple[str, ...]
    """Incoming lane, internal lane(s), outgoing lane."""


def read_net(net_file: str) -> sumolib.net.Net:
    return sumolib.net.readNet(net_file, withInternal=True, withPedestrianConnections=True)


def _lane_path(net: sumolib.net.Net, conn: sumolib.net.connection.Connection) -> tuple[str, ...]:
    path = [conn.getFromLane().getID()]
    via = conn.getViaLaneID()
    lane = net.getLane(via) if via else None
    guard = 0
    while lane is not None and lane.getEdge().getFunction() == "internal" and guard < 8:
        path.append(lane.getID())
        nxt = lane.getOutgoing()
        if not nxt:
            break
        c = nxt[0]
        lane = net.getLane(c.getViaLaneID()) if c.getViaLaneID() else None
        if lane is None:
            path.append(c.getToLane().getID())
        guard += 1
    if path[-1] != conn.getToLane().getID():
        path.append(conn.getToLane().getID())
    return tuple(path)


@dataclass
class JunctionTopology:
    """Movements of one junction of a sumolib net."""

    net: sumolib.net.Net
    junction_id: str
    movements: list[Movement] = field(default_factory=list)
    maneuver_of: dict[tuple[str, str], int] = field(default_factory=dict)

    @classmethod
    def of(cls, net: sumolib.net.Net, junction_id: str) -> JunctionTopology:
        if not net.hasNode(junction_id):
            known = sorted(n.getID() for n in net.getNodes() if n.getType() != "internal")
            raise SimError(
                f"unknown junction id {junction_id!r}; junctions in the net: {', '.join(known)}"
            )
        topo = cls(net=net, junction_id=junction_id)
        node = net.getNode(junction_id)
        for edge in node.getIncoming():
            if edge.getFunction() != "":
                continue
            for out_edge, conns in edge.getOutgoing().items():
                for conn in conns:
                    if not conn.getFromLane().allows("passenger") and not conn.getFromLane().allows(
                        "bicycle"
                    ):
                        continue
                    maneuver = DIRECTION_TO_MANEUVER.get(conn.getDirection())
                    if maneuver is None:
                        continue
                    topo.movements.append(
                        Movement(edge.getID(), out_edge.getID(), maneuver, _lane_path(net, conn))
                    )
                    topo.maneuver_of[(edge.getID(), out_edge.getID())] = MANEUVER_INDEX[maneuver]
        return topo

    @property
    def centre(self) -> np.ndarray:
        return np.asarray(self.net.getNode(self.junction_id).getCoord()[:2], dtype=float)

    def incoming_edges(self) -> list[str]:
        return sorted({m.in_edge for m in self.movements})

    def out_edge_for(self, in_edge: str, maneuver: str) -> str | None:
        """An outgoing edge reached from ``in_edge`` with ``maneuver`` (None if none)."""
        for m in self.movements:
            if m.in_edge == in_edge and m.maneuver == maneuver:
                return m.out_edge
        return None

    def maneuvers_from(self, in_edge: str) -> dict[str, str]:
        """``maneuver -> out_edge`` available from ``in_edge``."""
        out: dict[str, str] = {}
        for m in self.movements:
            if m.in_edge == in_edge:
                out.setdefault(m.maneuver, m.out_edge)
        return out

    def movement_lanes(self, in_edge: str, out_edge: str, maneuver: str) -> tuple[str, ...]:
        """Lane path of the movement: leftmost lane for a left turn, rightmost otherwise."""
        cands = [m for m in self.movements if m.in_edge == in_edge and m.out_edge == out_edge]
        if not cands:
            raise SimError(f"no movement from {in_edge!r} to {out_edge!r} at {self.junction_id!r}")
        index = [self.net.getLane(m.lane_ids[0]).getIndex() for m in cands]
        pick = int(np.argmax(index)) if maneuver == "left" else int(np.argmin(index))
        return cands[pick].lane_ids

    def travel_direction(self, in_edge: str) -> np.ndarray:
        """Unit vector of travel at the end of ``in_edge`` (last shape segment)."""
        shape = np.asarray(self.net.getEdge(in_edge).getShape(), dtype=float)[:, :2]
        d = shape[-1] - shape[max(len(shape) - 2, 0)]
        return d / max(float(np.linalg.norm(d)), 1e-9)

    def edge_for_approach(self, approach: str) -> str:
        """The incoming edge whose travel direction best matches ``approach`` (cosine)."""
        want = np.asarray(APPROACH_TRAVEL[approach])
        edges = self.incoming_edges()
        if not edges:
            raise SimError(f"junction {self.junction_id!r} has no incoming vehicle edges")
        return max(edges, key=lambda e: float(self.travel_direction(e) @ want))


def heading_from_sumo_angle(angle_deg: np.ndarray) -> np.ndarray:
    """SUMO angle (degrees, clockwise from north) -> radians counter-clockwise from +x."""
    rad = np.radians(90.0 - np.asarray(angle_deg, dtype=float))
    return (rad + math.pi) % (2 * math.pi) - math.pi
