"""The ego appears only where its footprint is clear: upstream or later, never overlapping."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scenarios.loader import load_scenario
from scenarios.spec import Demand, Ego, Episode, Mix, Network, Scenario, Signals, TurnRatios
from sim.errors import SimError
from sim.metrics.episode import corners, footprint_gap
from sim.worlds.sumo.runtime import EGO_INSERT_GAP_M, EGO_INSERT_MAX_SHIFT_M, clear_front_position


def _ego_gap(snap) -> float:
    """Smallest footprint gap between the ego and any other road user, m."""
    e = snap.ego
    others = np.arange(snap.num_agents) != e
    if not others.any():
        return math.inf
    ego_box = corners(snap.xy[e : e + 1], snap.heading[e : e + 1], snap.size[e : e + 1])
    boxes = corners(snap.xy[others], snap.heading[others], snap.size[others])
    return float(footprint_gap(np.repeat(ego_box, boxes.shape[0], 0), boxes).min())


def _first_ego_snapshot(world, seed: int, max_steps: int = 400):
    snap = world.reset(seed)
    for _ in range(max_steps):
        if snap.has_ego:
            return snap
        snap = world.step(None)
    raise AssertionError("the ego never appeared")


def test_clear_front_position_known_answers() -> None:
    cands = [100.0, 99.0, 98.0, 97.0, 96.0, 95.0]
    # a stopped car whose rear is at 99 (front 103.5): the ego (10 m/s, 4.5 m) needs
    # 1 m + 10 * 0.5 s + 100 / 8 m = 18.5 m to it -> nothing in 95..100 fits
    stopped = (np.array([103.5]), np.array([4.5]), np.array([0.0]), np.array([4.5]))
    assert clear_front_position(cands, 4.5, 10.0, *stopped) is None
    # the same car at the ego's speed: only the bumper gap counts -> front <= 98
    same = (np.array([103.5]), np.array([4.5]), np.array([10.0]), np.array([4.5]))
    assert clear_front_position(cands, 4.5, 10.0, *same) == 98.0
    # overlapping the nominal spot, but moving away faster: the first spot behind it + gap
    over = (np.array([100.5]), np.array([4.5]), np.array([12.0]), np.array([4.5]))
    assert clear_front_position(cands, 4.5, 10.0, *over) == 95.0
    # a faster follower: 1 m + 2 * 0.5 + 4 / 9 = 2.44 m behind the ego's rear by the braking
    # rule, 2 m/s * 3 s = 6 m by the time to collision at insertion
    follower = (np.array([89.0]), np.array([4.5]), np.array([12.0]), np.array([4.5]))
    assert clear_front_position(cands, 4.5, 10.0, *follower) == 100.0  # rear 95.5: 6.5 m
    assert clear_front_position([99.0], 4.5, 10.0, *follower) is None  # rear 94.5: 5.5 m
    # a leader 4 m/s slower: the braking rule asks 1 + 2 + 2 = 5 m, the TTC rule 12 m
    slower = (np.array([110.0]), np.array([4.5]), np.array([6.0]), np.array([4.5]))
    assert clear_front_position([100.0, 94.0, 93.5], 4.5, 10.0, *slower) == 93.5
    empty = (np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
    assert clear_front_position(cands, 4.5, 10.0, *empty) == 100.0


@pytest.mark.parametrize("seed", [0, 4, 1001])
def test_preset_ego_never_starts_overlapping(make_world, seed: int) -> None:
    """sumo_cross seed 4 used to insert the ego onto a car (a collision at t = 60 s); 1001
    onto a faster follower's bumper."""
    scenario = load_scenario("sumo_cross", shift_level=0.0)
    scenario = scenario.model_copy(
        update={"episode": scenario.episode.model_copy(update={"duration_s": 30.0})}
    )
    world = make_world(scenario)
    snap = _first_ego_snapshot(world, seed)
    assert _ego_gap(snap) >= EGO_INSERT_GAP_M - 0.5  # minus a step of relative motion
    assert not [c for c in snap.collisions if c.involves(snap.ego_id)]
    nominal = world._ego.spawn.depart_pos_m
    assert nominal - EGO_INSERT_MAX_SHIFT_M - 1e-6 <= world.ego_start_pos_m <= nominal + 1e-6
    # it starts inside the radius of interest, so the snapshot shows what is ahead of it
    front = snap.xy[snap.ego] + 0.5 * snap.size[snap.ego, 0] * np.array(
        [math.cos(snap.heading[snap.ego]), math.sin(snap.heading[snap.ego])]
    )
    assert np.hypot(*(front - world.topo.centre)) <= scenario.episode.radius_m + 0.5
    assert world.ego_depart_t_s == pytest.approx(snap.t_s)
    again = _first_ego_snapshot(world, seed)  # deterministic
    assert again.t_s == snap.t_s and np.array_equal(again.xy, snap.xy)


def _queued_scenario() -> Scenario:
    """One lane, 700 vehicles/h from the south, red for the south from t = 30 s: at the
    ego's departure (t = 55 s) a queue covers its nominal start 15 m before the stop line;
    it discharges on green from t = 60 s."""
    return Scenario(
        network=Network(lanes=1, crossings=False, signals=Signals(cycle_s=60.0, green_split=0.5)),
        demand=Demand(
            flow_vph=700.0,
            flow_scale={"east": 0.1, "west": 0.1, "north": 0.1},
            turns=TurnRatios(straight=1.0, left=0.0, right=0.0),
            mix=Mix(car=1.0, truck=0.0, bus=0.0, motorcycle=0.0, bicycle=0.0, pedestrian=0.0),
        ),
        ego=Ego(approach="south", turn="straight", start_offset_m=15.0),
        episode=Episode(warmup_s=55.0, duration_s=60.0),
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_queued_lane_delays_or_shifts_the_ego(make_world, seed: int) -> None:
    world = make_world(_queued_scenario())
    snap = _first_ego_snapshot(world, seed, max_steps=600)
    assert _ego_gap(snap) >= EGO_INSERT_GAP_M - 0.5
    assert not [c for c in snap.collisions if c.involves(snap.ego_id)]
    moved = world.ego_start_pos_m < world._ego.spawn.depart_pos_m - 1e-6
    delayed = world.ego_depart_t_s > world._t0 + 1e-6
    assert moved or delayed  # the nominal spot was in the queue


def test_max_insert_shift_keeps_the_front_inside_the_radius() -> None:
    from sim.worlds.sumo.runtime import max_insert_shift_m

    lane = [(0.0, -200.0), (0.0, -10.0)]  # a straight approach towards the centre (0, 0)
    centre = np.zeros(2)
    # front at lane position 150 (y = -50): 20 m upstream it is 70 m from the centre
    assert max_insert_shift_m(lane, 150.0, centre, 70.0) == pytest.approx(20.0)
    assert max_insert_shift_m(lane, 150.0, centre, 500.0) == EGO_INSERT_MAX_SHIFT_M
    assert max_insert_shift_m(lane, 100.0, centre, 70.0) == 0.0  # already outside


# -- a scripted lane: stopped cars placed over the ego's start before it is due ----------------


def _quiet_scenario(duration_s: float = 2.0) -> Scenario:
    """One lane, almost no traffic (the lane's occupants are the test's), the ego going
    straight from the south 50 m before its stop line, due at the end of the warm-up."""
    return Scenario(
        network=Network(lanes=1, crossings=False),
        demand=Demand(
            flow_vph=20.0,
            turns=TurnRatios(straight=1.0, left=0.0, right=0.0),
            mix=Mix(car=1.0, truck=0.0, bus=0.0, motorcycle=0.0, bicycle=0.0, pedestrian=0.0),
        ),
        ego=Ego(approach="south", turn="straight", start_offset_m=50.0),
        episode=Episode(warmup_s=5.0, duration_s=duration_s),
    )


def _park_cars(world, seed: int, fronts_m: list[float]) -> None:
    """Warm the world up for ``seed``, then stand cars with their fronts at ``fronts_m`` (lane
    positions on the ego's start lane), held at 0 m/s; one SUMO step puts them in place."""
    import libsumo

    world.warm_up(seed)
    spawn = world._ego.spawn
    libsumo.route.add("parked_route", list(spawn.edges))
    for i, front in enumerate(fronts_m):
        vid = f"parked{i}"
        libsumo.vehicle.add(
            vid, "parked_route", depart="now", departLane=str(spawn.lane_index),
            departPos=f"{front:.2f}", departSpeed="0",
        )  # fmt: skip
        libsumo.vehicle.setSpeedMode(vid, 0)
        libsumo.vehicle.setSpeed(vid, 0.0)
    libsumo.simulationStep()
    placed = sorted(libsumo.vehicle.getLanePosition(f"parked{i}") for i in range(len(fronts_m)))
    assert placed == pytest.approx(sorted(fronts_m), abs=0.01)


def test_occupied_start_inserts_the_ego_upstream_and_records_where(make_world) -> None:
    """A stopped car over the nominal start: the ego appears upstream, inside the radius,
    slower than asked (at 10 m/s it would need 30 m to the car: outside the radius), and its
    record says where, when and how fast, as SUMO has it."""
    import libsumo

    world = make_world(_quiet_scenario())
    spawn = world._ego.spawn
    nominal = spawn.depart_pos_m
    assert spawn.max_shift_m > 5.0  # room upstream inside the radius
    _park_cars(world, 0, [nominal + 1.2])  # rear 3.3 m behind the nominal front
    snap = world.reset(0)
    assert snap.has_ego
    rec = world.ego_start
    lane_len = libsumo.lane.getLength(spawn.start_lane)
    front = libsumo.vehicle.getLanePosition("ego")
    assert rec["shift_m"] > 0.5 and rec["shift_m"] <= spawn.max_shift_m + 1e-6
    assert rec["start_offset_m"] == pytest.approx(lane_len - front, abs=1e-3)
    assert rec["start_offset_m"] == pytest.approx(50.0 + rec["shift_m"], abs=1e-6)
    assert rec["nominal_offset_m"] == 50.0 and rec["nominal_speed_mps"] == 10.0
    assert 0.0 <= rec["start_speed_mps"] < 10.0
    assert libsumo.vehicle.getSpeed("ego") == pytest.approx(rec["start_speed_mps"], abs=1e-6)
    assert rec["depart_t_s"] == pytest.approx(snap.t_s) and rec["delay_s"] >= 0.0
    # behind the car, when placed (a step before ``front``), with the bumper gap and the room
    # to stop from its speed (braking rule, 3 s time to collision)
    rear_of_car = nominal + 1.2 - libsumo.vehicle.getLength("parked0")
    v = rec["start_speed_mps"]
    placed = front - v * world.dt_s
    need = max(EGO_INSERT_GAP_M + 0.5 * v + v * v / 8.0, 3.0 * v)
    assert rear_of_car - placed >= need - 1e-6
    assert _ego_gap(snap) >= EGO_INSERT_GAP_M - 1e-6
    assert not snap.collisions


def test_free_start_keeps_the_nominal_spot_and_speed(make_world) -> None:
    """Nothing near the start: the record says exactly what the scenario asked."""
    world = make_world(_quiet_scenario())
    _park_cars(world, 1, [])
    world.reset(1)
    rec = world.ego_start
    assert rec["shift_m"] == pytest.approx(0.0, abs=1e-6)
    assert rec["start_offset_m"] == pytest.approx(50.0, abs=1e-6)
    assert rec["start_speed_mps"] == rec["nominal_speed_mps"] == 10.0


def test_no_clear_spot_until_the_end_is_one_line_error(make_world) -> None:
    """Stopped cars 8 m apart from the nominal start to past the radius: the ego fits
    nowhere, not even standing, so the episode ends in one SimError line."""
    world = make_world(_quiet_scenario(duration_s=1.0))
    spawn = world._ego.spawn
    nominal = spawn.depart_pos_m
    fronts = [nominal + 1.2 - 8.0 * k for k in range(int((spawn.max_shift_m + 16.0) // 8.0) + 1)]
    _park_cars(world, 2, fronts)
    snap = world.reset(2)
    with pytest.raises(SimError) as err:
        while not world.done:
            assert not snap.has_ego and world.ego_start is None
            snap = world.step(None)
    text = str(err.value)
    assert "\n" not in text and "no clear spot" in text and spawn.start_lane in text


def test_insert_spot_prefers_the_asked_speed_then_the_fastest_that_fits() -> None:
    from sim.worlds.sumo.runtime import ego_insert_spot

    def lane(fronts, speeds):
        n = len(fronts)
        return (np.array(fronts, float), np.full(n, 4.5), np.array(speeds, float), np.full(n, 4.5))

    # a car at the ego's speed just ahead: the asked speed, 1 m behind it (front 135.5 - 0.2)
    assert ego_insert_spot(139.8, 10.0, 0.1, 4.5, 9.5, lane([141.0], [10.0])) == (135.3, 10.0)
    # the same car standing: 10 m/s needs 30 m (TTC 3 s); the fastest speed with a clear spot
    # in the 9.5 m window is 2 m/s (3 s * 2 m/s = 6 m to its rear at 136.5)
    x, v = ego_insert_spot(139.8, 10.0, 0.1, 4.5, 9.5, lane([141.0], [0.0]))
    assert v == 2.0 and x == pytest.approx(130.1)
    # a standing queue over the whole window: nothing, even standing
    assert ego_insert_spot(139.8, 10.0, 0.1, 4.5, 9.5, lane([141.0, 133.0, 125.0], [0] * 3)) is None
    # a gap of exactly the ego plus two bumper gaps between standing cars: only standing
    # fits, and the speed grid reaches 0 from an asked speed off the grid (13.89 m/s)
    x, v = ego_insert_spot(139.5, 13.89, 0.1, 4.5, 9.5, lane([141.0, 130.0], [0.0, 0.0]))
    assert v == 0.0 and x == pytest.approx(135.5)
