"""Where the ego of a SUMO world starts, drives and leaves: one :class:`EgoSpawn` per world.

- Generated networks: the movement from ``ego.approach`` with ``ego.turn`` on the arm's
  ``<arm>_in`` edge, on the leftmost lane that makes a left turn (rightmost otherwise,
  :meth:`JunctionTopology.movement_lanes`), its front ``ego.start_offset_m`` before the stop
  line; a turn that does not exist, or an offset longer than the approach lane, is a SimError.
  The ego leaves the simulation on its exit lane, ``EXIT_INSIDE_RADIUS_M`` inside the radius
  (:func:`sim.worlds.sumo.egoplan.exit_point`), as on file networks.
- File networks: :func:`sim.worlds.sumo.egoplan.plan_ego` (compass approach, the movement's car
  lane, a start up to several edges upstream, an exit beyond the junction).

Either way the ego departs at ``min(ego.target_speed_mps, start lane's limit)`` and may be
inserted up to ``max_shift_m`` upstream of its nominal start while its front stays within the
radius (:func:`sim.worlds.sumo.runtime.max_insert_shift_m`), slower where only that fits
(:mod:`sim.worlds.sumo.ego_control`).
"""

from __future__ import annotations

from dataclasses import dataclass

from scenarios.spec import Ego
from sim.errors import SimError
from sim.worlds.sumo.egoplan import EgoPlan, exit_point, plan_ego
from sim.worlds.sumo.netgen import ARM_OF_APPROACH
from sim.worlds.sumo.runtime import max_insert_shift_m
from sim.worlds.sumo.topology import JunctionTopology


@dataclass(frozen=True)
class EgoSpawn:
    """The ego's route and start in a SUMO world.

    Attributes:
        lanes: the movement's lanes through the studied junction (approach lane first).
        path: file networks: every lane the ego drives on, start lane first (``None`` on
            generated networks).
        stop_s_m: file networks: arc length of the stop line along ``path`` (drawn metres).
        edges: the route, start edge to exit edge.
        start_lane: the lane the ego is inserted on; ``lane_index`` its index on its edge.
        exit_lane: the lane on which the ego leaves the simulation, at ``arrival_pos_m``
            (SUMO's lane metres).
        depart_pos_m: the nominal front position on ``start_lane`` (SUMO's lane metres).
        depart_speed_mps: the speed it is inserted with where that fits, m/s (SUMO's).
        max_shift_m: how far upstream of ``depart_pos_m`` it may appear, metres.
        start_offset_m: its nominal front's distance before the stop line (drawn metres).
    """

    lanes: tuple[str, ...]
    path: tuple[str, ...] | None
    stop_s_m: float | None
    edges: tuple[str, ...]
    start_lane: str
    lane_index: int
    exit_lane: str
    arrival_pos_m: float
    depart_pos_m: float
    depart_speed_mps: float
    max_shift_m: float
    start_offset_m: float


def generated_ego_spawn(topo: JunctionTopology, ego: Ego, radius_m: float) -> EgoSpawn:
    """The ego's spawn on a generated network (see the module docstring).

    Raises:
        SimError: the turn does not exist from the approach, or the start offset exceeds
            the approach lane's length.
    """
    in_edge = f"{ARM_OF_APPROACH[ego.approach.value]}_in"
    out_edge = topo.out_edge_for(in_edge, ego.turn.value)
    if out_edge is None:
        have = ", ".join(sorted(topo.maneuvers_from(in_edge))) or "none"
        raise SimError(
            f"ego.turn = {ego.turn.value!r} does not exist from approach "
            f"{ego.approach.value!r} (edge {in_edge}); available: {have}"
        )
    lanes = topo.movement_lanes(in_edge, out_edge, ego.turn.value)
    lane = topo.net.getLane(lanes[0])
    if ego.start_offset_m > lane.getLength():
        raise SimError(
            f"ego.start_offset_m = {ego.start_offset_m} exceeds the approach lane length "
            f"{lane.getLength():.1f} m"
        )
    # the ego leaves inside the radius of interest, as on file networks: further on it
    # drives towards road users the snapshot does not show (seed 5001 of sumo_cross,
    # going straight, rear-ended a bicycle 40 m outside the radius at 10 m/s)
    _, down, arrival_pos = exit_point(topo, lanes[-1], radius_m)
    depart_pos = lane.getLength() - ego.start_offset_m
    return EgoSpawn(
        lanes=lanes,
        path=None,
        stop_s_m=None,
        edges=(in_edge, out_edge),
        start_lane=lanes[0],
        lane_index=lane.getIndex(),
        exit_lane=down[-1] if down else lanes[-1],
        arrival_pos_m=arrival_pos,
        depart_pos_m=depart_pos,
        depart_speed_mps=min(ego.target_speed_mps, lane.getSpeed()),
        max_shift_m=max_insert_shift_m(lane.getShape(), depart_pos, topo.centre, radius_m),
        start_offset_m=float(ego.start_offset_m),
    )


def file_ego_spawn(topo: JunctionTopology, ego: Ego, radius_m: float) -> tuple[EgoSpawn, EgoPlan]:
    """The ego's spawn on a file network and the :class:`EgoPlan` it comes from.

    Raises:
        SimError: from :func:`~sim.worlds.sumo.egoplan.plan_ego` (a movement that does not
            exist, an explicit offset longer than the road).
    """
    plan = plan_ego(
        topo,
        ego.approach.value,
        ego.turn.value,
        ego.start_offset_m,
        offset_explicit="start_offset_m" in ego.model_fields_set,
        radius_m=radius_m,
    )
    start = topo.net.getLane(plan.start_lane)
    spawn = EgoSpawn(
        lanes=plan.movement.lane_ids,
        path=plan.lane_path,
        stop_s_m=plan.stop_s_m,
        edges=tuple(plan.edges),
        start_lane=plan.start_lane,
        lane_index=plan.start_lane_index,
        exit_lane=plan.lane_path[-1],
        arrival_pos_m=plan.arrival_pos_m,
        depart_pos_m=plan.depart_pos_m,
        depart_speed_mps=min(ego.target_speed_mps, start.getSpeed()),
        max_shift_m=max_insert_shift_m(start.getShape(), plan.depart_pos_m, topo.centre, radius_m),
        start_offset_m=float(plan.start_offset_m),
    )
    return spawn, plan
