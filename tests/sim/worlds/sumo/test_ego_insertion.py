"""The ego appears only where its footprint is clear: upstream or later, never overlapping."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scenarios.loader import load_scenario
from scenarios.spec import Demand, Ego, Episode, Mix, Network, Scenario, Signals, TurnRatios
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
