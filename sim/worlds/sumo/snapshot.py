"""Turn libsumo's context-subscription results into ground-truth :class:`Snapshot` arrays.

One context subscription on the studied junction per domain (vehicles, persons) returns every
agent within the radius in one call; libsumo merges both domains into one ``id -> values``
dict, and vehicles are told apart by their acceleration variable (persons have none; their
acceleration is the finite difference of speed). Positions are SUMO's front-bumper points,
shifted half a length back to the footprint centre; headings go from SUMO's angle (degrees,
clockwise from north) to radians counter-clockwise from +x. Kinds come from the vClass of the
vType (:data:`VCLASS_KIND`; unknown classes count as cars). Integer ids are handed out in order
of first sight (the ego is always 0), stable for the episode.

Declared vs drawn lane lengths: SUMO moves vehicles in *lane metres* (a lane's declared
``length``) and draws them on the lane's shape, so where the two differ a vehicle's position
advances ``drawn / declared x speed x step`` per step. On ``file`` networks every speed,
acceleration and lane position of a vehicle is converted to drawn metres with its lane's
factor (``lane_factors``), and so is its footprint's length (SUMO's vehicle lengths are lane
metres too: a 5 m car covers 5 lane metres, drawn ``5 x factor`` long), so positions, gaps,
distances along lanes and speeds agree, and a TTC (gap over closing speed) is SUMO's.
Generated networks have no such lanes (netconvert's lengths are the shapes'); no factor is
applied there.
"""

from __future__ import annotations

import math

import libsumo
import numpy as np

from predictors.base import KINDS
from sim.types import KIND_INDEX, Collision
from sim.worlds.sumo.topology import JunctionTopology

tc = libsumo.constants
VEHICLE_VARS = (
    tc.VAR_POSITION,
    tc.VAR_ANGLE,
    tc.VAR_SPEED,
    tc.VAR_ACCELERATION,
    tc.VAR_TYPE,
    tc.VAR_ROUTE_ID,
    tc.VAR_LANE_ID,  # lane and front position on it: SUMO-style SSM geometry (sim/metrics/ssm.py)
    tc.VAR_LANEPOSITION,
)
PERSON_VARS = (tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED, tc.VAR_TYPE)
EGO_ID = "ego"

VCLASS_KIND = {
    "passenger": "car",
    "private": "car",
    "taxi": "car",
    "evehicle": "car",
    "emergency": "car",
    "authority": "car",
    "army": "car",
    "vip": "car",
    "hov": "car",
    "custom1": "car",
    "custom2": "car",
    "delivery": "car",
    "truck": "truck",
    "trailer": "truck",
    "bus": "bus",
    "coach": "bus",
    "tram": "bus",
    "rail_urban": "bus",
    "motorcycle": "motorcycle",
    "moped": "motorcycle",
    "bicycle": "bicycle",
    "scooter": "bicycle",
    "pedestrian": "pedestrian",
    "wheelchair": "pedestrian",
}


LENGTH_TOLERANCE = 1e-4
"""Relative difference of declared and drawn length below which a lane gets no factor."""


def lane_factors(net) -> dict[str, float]:
    """``lane id -> drawn / declared length`` of the vehicle lanes of a sumolib net (internal
    lanes included) where the two differ by more than :data:`LENGTH_TOLERANCE`."""
    out: dict[str, float] = {}
    for edge in net.getEdges(withInternal=True):
        for lane in edge.getLanes():
            shape = np.asarray(lane.getShape(), dtype=float)[:, :2]
            drawn = float(np.linalg.norm(np.diff(shape, axis=0), axis=1).sum())
            declared = float(lane.getLength())
            if declared > 0 and drawn > 0 and abs(drawn / declared - 1.0) > LENGTH_TOLERANCE:
                out[lane.getID()] = drawn / declared
    return out


class SnapshotBuilder:
    """Per-episode caches (types, routes, ids) and the conversion of one step's results."""

    def __init__(
        self, topo: JunctionTopology, dt_s: float, lane_factors: dict[str, float] | None = None
    ) -> None:
        self.topo = topo
        self.dt_s = dt_s
        self.lane_factors = lane_factors or {}
        """lane id -> drawn length / declared length, where they differ (file networks)."""
        self._types: dict[str, tuple[int, float, float, bool]] = {}
        self._route_maneuver: dict[str, int] = {}
        self.reset()

    def reset(self) -> None:
        self.int_ids: dict[str, int] = {EGO_ID: 0}
        self._prev_person_speed: dict[str, float] = {}
        self._route_maneuver.clear()

    def int_id(self, sumo_id: str) -> int:
        got = self.int_ids.get(sumo_id)
        if got is None:
            got = self.int_ids[sumo_id] = len(self.int_ids)
        return got

    def type_info(self, type_id: str) -> tuple[int, float, float, bool]:
        """``(kind index, length_m, width_m, is_person)`` of a vType."""
        info = self._types.get(type_id)
        if info is None:
            vclass = libsumo.vehicletype.getVehicleClass(type_id)
            kind = VCLASS_KIND.get(vclass, "car")
            info = (
                KIND_INDEX[kind],
                libsumo.vehicletype.getLength(type_id),
                libsumo.vehicletype.getWidth(type_id),
                kind == "pedestrian",
            )
            self._types[type_id] = info
        return info

    def route_maneuver(self, route_id: str) -> int:
        """Maneuver index the route makes at the junction, -1 if it does not cross it."""
        got = self._route_maneuver.get(route_id)
        if got is None:
            got = -1
            edges = libsumo.route.getEdges(route_id)
            table = self.topo.maneuver_of
            for a, b in zip(edges[:-1], edges[1:], strict=False):
                if (a, b) in table:
                    got = table[(a, b)]
                    break
            self._route_maneuver[route_id] = got
        return got

    def arrays(self, results: dict) -> dict:
        """Snapshot arrays from merged context-subscription ``results``, rows sorted by id
        (plus ``lane_of``: vehicle id -> (lane id, front position on the lane, m))."""
        keys = sorted(results)
        n = len(keys)
        # per-agent values gathered in Python lists (an element write into a numpy array
        # costs more than the arithmetic), converted once: the same float64 values
        ids: list[int] = []
        kind: list[int] = []
        xy: list[tuple[float, float]] = []
        heading: list[float] = []
        speed: list[float] = []
        accel: list[float] = []
        size: list[tuple[float, float]] = []
        maneuver: list[int] = []
        ego = -1
        lane_of: dict[int, tuple[str, float]] = {}
        seen_persons: dict[str, float] = {}
        for row, sid in enumerate(keys):
            vals = results[sid]
            k, length, width, _ = self.type_info(vals[tc.VAR_TYPE])
            x, y = vals[tc.VAR_POSITION]
            h = math.radians(90.0 - vals[tc.VAR_ANGLE])
            v = vals[tc.VAR_SPEED]
            # SUMO's lane metres -> drawn metres on a lane whose declared length differs
            f = self.lane_factors.get(vals.get(tc.VAR_LANE_ID) or "") if self.lane_factors else None
            if f is not None:
                length = length * f
            half = 0.5 * length
            int_id = self.int_id(sid)
            cos_h, sin_h = math.cos(h), math.sin(h)
            ids.append(int_id)
            kind.append(k)
            xy.append((x - half * cos_h, y - half * sin_h))
            heading.append(math.atan2(sin_h, cos_h))
            v_row = max(v, 0.0)
            size.append((length, width))
            a = vals.get(tc.VAR_ACCELERATION)
            m_row = -1
            if a is None:  # a person
                prev = self._prev_person_speed.get(sid)
                a_row = 0.0 if prev is None else (v - prev) / self.dt_s
                seen_persons[sid] = v
            else:
                a_row = a
                m_row = self.route_maneuver(vals[tc.VAR_ROUTE_ID])
                lane = vals.get(tc.VAR_LANE_ID)
                if lane:
                    pos = float(vals[tc.VAR_LANEPOSITION])
                    if f is not None:
                        pos, v_row, a_row = pos * f, v_row * f, a_row * f
                    lane_of[int_id] = (lane, pos)
            speed.append(v_row)
            accel.append(a_row)
            maneuver.append(m_row)
            if sid == EGO_ID:
                ego = row
        self._prev_person_speed = seen_persons
        return {
            "ids": np.array(ids, dtype=np.int64),
            "kind": np.array(kind, dtype=np.int64),
            "xy": np.array(xy, dtype=np.float64).reshape(n, 2),
            "heading": np.array(heading, dtype=np.float64),
            "speed": np.array(speed, dtype=np.float64),
            "accel": np.array(accel, dtype=np.float64),
            "size": np.array(size, dtype=np.float64).reshape(n, 2),
            "route_maneuver": np.array(maneuver, dtype=np.int64),
            "ego": ego,
            "lane_of": lane_of,
        }

    def collisions(self) -> tuple[Collision, ...]:
        """This step's collisions (SUMO's list), with kinds; involving persons -> pedestrian."""
        out = []
        for c in libsumo.simulation.getCollisions():
            ck = self.type_info(c.colliderType)
            vk = self.type_info(c.victimType)
            if ck[3] or vk[3]:
                kind = "pedestrian"
            elif c.type == "junction":
                kind = "junction"
            else:
                kind = "vehicle"
            out.append(
                Collision(
                    collider=self.int_id(c.collider),
                    victim=self.int_id(c.victim),
                    kind=kind,
                    collider_kind=_kind_name(ck[0]),
                    victim_kind=_kind_name(vk[0]),
                )
            )
        return tuple(out)


def _kind_name(index: int) -> str:
    return KINDS[index]
