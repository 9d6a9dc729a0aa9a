"""What the studied junction looks like to the rest of the SUMO backend (read with sumolib).

- incoming and outgoing normal edges of the junction that carry vehicles;
- the maneuver of every (incoming edge, outgoing edge) movement. Generated networks use
  netconvert's connection direction alone (``s`` straight, ``l``/``L``/``t`` left, ``r``/``R``
  right). ``file`` networks (``geometric=True``) keep U-turns apart and use the connection's
  geometry where SUMO's direction is vague: ``s`` straight, ``t`` U-turn, ``l`` left, ``r``
  right; a partial ``L``/``R`` is straight when the turning angle (incoming lane's last
  segment to outgoing lane's first, :attr:`Movement.angle_deg`) is within
  :data:`STRAIGHT_MAX_DEG`, else left/right. The predictors' maneuver classes have no U-turn:
  a U-turn's route is labelled ``left`` (right-hand traffic) in :attr:`maneuver_of`;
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
STRAIGHT_MAX_DEG = 30.0
"""A partial left/right (``L``/``R``) turning less than this is classed straight, degrees."""
IDEAL_ANGLE_DEG = {"straight": 0.0, "left": 90.0, "right": -90.0, "uturn": 180.0}
"""The turning angle each maneuver ideally has; the ego takes the closest movement."""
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
    direction: str = ""
    """SUMO's link direction (``s``, ``t``, ``l``, ``r``, ``L``, ``R``)."""
    angle_deg: float = 0.0
    """Turning angle, degrees, counter-clockwise positive (left turns > 0), in (-180, 180]."""

    @property
    def label(self) -> str:
        """The predictors' maneuver class (``MANEUVERS`` has no U-turn: it is ``left``)."""
        return "left" if self.maneuver == "uturn" else self.maneuver


def _unit(d: np.ndarray) -> np.ndarray:
    return d / max(float(np.linalg.norm(d)), 1e-9)


def turning_angle(net: sumolib.net.Net, conn: sumolib.net.connection.Connection) -> float:
    """Signed angle from the incoming lane's last segment to the outgoing lane's first, degrees
    (counter-clockwise positive); a turnaround whose sign is lost to rounding is +180."""
    a = np.asarray(conn.getFromLane().getShape(), dtype=float)[:, :2]
    b = np.asarray(conn.getToLane().getShape(), dtype=float)[:, :2]
    u, v = _unit(a[-1] - a[-2]), _unit(b[1] - b[0])
    angle = math.degrees(math.atan2(u[0] * v[1] - u[1] * v[0], float(u @ v)))
    return 180.0 if angle <= -179.0 else angle


def classify(direction: str, angle_deg: float) -> str | None:
    """The maneuver of a file network's connection (see the module docstring); None for a
    direction SUMO could not classify."""
    if direction == "s":
        return "straight"
    if direction == "t":
        return "uturn"
    if direction in ("l", "r"):
        return "left" if direction == "l" else "right"
    if direction in ("L", "R"):
        if abs(angle_deg) < STRAIGHT_MAX_DEG:
            return "straight"
        return "left" if direction == "L" else "right"
    return None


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
    def of(
        cls, net: sumolib.net.Net, junction_id: str, geometric: bool = False
    ) -> JunctionTopology:
        """The movements of ``junction_id``; ``geometric`` for file networks (module docstring).

        Raises:
            SimError: unknown junction id (the message lists the net's junctions).
        """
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
                    direction = conn.getDirection()
                    angle = turning_angle(net, conn) if geometric else 0.0
                    if geometric:
                        maneuver = classify(direction, angle)
                    else:
                        maneuver = DIRECTION_TO_MANEUVER.get(direction)
                    if maneuver is None:
                        continue
                    topo.movements.append(
                        Movement(
                            edge.getID(),
                            out_edge.getID(),
                            maneuver,
                            _lane_path(net, conn),
                            direction,
                            angle,
                        )
                    )
                    label = topo.movements[-1].label
                    topo.maneuver_of[(edge.getID(), out_edge.getID())] = MANEUVER_INDEX[label]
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
