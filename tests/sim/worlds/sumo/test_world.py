"""SumoWorld end to end: collisions, road users, maneuvers, signals, guards.

The checks every World passes (protocol, snapshot types and shapes, time, determinism, road
map fields) are in ``tests/sim/worlds/test_conformance.py``; these are SUMO's own.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from predictors.base import KINDS
from sim.errors import SimError
from sim.types import KIND_INDEX, MANEUVER_INDEX, Snapshot


def _rollout(world, seed: int, steps: int, accel: float = 0.0) -> list[Snapshot]:
    snaps = [world.reset(seed)]
    for _ in range(steps):
        snaps.append(world.step(accel))
    return snaps


def test_the_ego_is_agent_0_and_sees_its_signal(make_world, mixed_scenario) -> None:
    world = make_world(mixed_scenario(warmup_s=15.0, duration_s=1.0))
    snap = world.reset(1)
    assert snap.has_ego and snap.ego_id == 0
    assert snap.signal_state.shape[0] > 0  # a signalised cross: every head is reported
    assert snap.ego_signal in ("G", "g", "y", "r")


def test_hard_braking_stops_the_ego_without_reversing(make_world, mixed_scenario) -> None:
    world = make_world(mixed_scenario(warmup_s=5.0, duration_s=2.0))
    snap = world.reset(3)
    assert snap.heading[snap.ego] == pytest.approx(math.pi / 2, abs=1e-6)  # north from the south
    for _ in range(200):
        if world.done:
            break
        snap = world.step(-9.0)
        assert snap.speed[snap.ego] >= 0.0
    assert snap.speed[snap.ego] == 0.0


def test_ego_departs_later(make_world, mixed_scenario) -> None:
    scenario = mixed_scenario(warmup_s=5.0, duration_s=3.0)
    ego = scenario.ego.model_copy(update={"depart_s": 1.0})
    scenario = scenario.model_copy(update={"ego": ego})
    world = make_world(scenario)
    snaps = _rollout(world, 0, 12)
    present = [s.has_ego for s in snaps]
    assert present == [False] * 10 + [True] * 3
    assert snaps[10].t_s == pytest.approx(6.0)


def test_red_light_run_at_speed_collides(make_world, red_light_scenario) -> None:
    world = make_world(red_light_scenario)
    snap = world.reset(0)
    assert snap.ego_signal == "r"
    hits = []
    while not world.done and not hits:
        snap = world.step(1.0)
        hits = [c for c in snap.collisions if c.involves(0)]
    assert hits, "the ego ran the red light into cross traffic without a collision"
    assert hits[0].kind in ("junction", "vehicle")
    assert {hits[0].collider_kind, hits[0].victim_kind} == {"car"}


def test_pedestrians_and_bicycles_appear(make_world, mixed_scenario) -> None:
    world = make_world(mixed_scenario(warmup_s=30.0, duration_s=30.0))
    seen: set[int] = set()
    snap = world.reset(0)
    while True:
        seen |= set(snap.kind.tolist())
        if world.done:
            break
        snap = world.step(0.0)
    assert KIND_INDEX["pedestrian"] in seen and KIND_INDEX["bicycle"] in seen
    ped = KIND_INDEX["pedestrian"]
    rows = snap.kind == ped
    assert np.all(snap.route_maneuver[rows] == -1)
    assert np.all(snap.size[rows, 0] < 1.0)
    assert {KINDS[k] for k in seen} >= {"car", "pedestrian", "bicycle"}


def test_default_preset_has_pedestrians_and_bicycles(make_world) -> None:
    from scenarios.loader import load_scenario

    preset = load_scenario("sumo_cross")
    episode = preset.episode.model_copy(update={"warmup_s": 30.0, "duration_s": 10.0})
    world = make_world(preset.model_copy(update={"episode": episode}))
    snap = world.reset(0)
    seen = set(snap.kind.tolist())
    while not world.done:
        snap = world.step(0.0)
        seen |= set(snap.kind.tolist())
    assert {KIND_INDEX["pedestrian"], KIND_INDEX["bicycle"], KIND_INDEX["car"]} <= seen


def test_route_maneuvers_match_turn_geometry(make_world, mixed_scenario) -> None:
    world = make_world(mixed_scenario(warmup_s=10.0, duration_s=40.0))
    first: dict[int, tuple[float, int]] = {}
    last: dict[int, float] = {}
    snap = world.reset(2)
    while not world.done:
        snap = world.step(0.0)
        for row in range(snap.num_agents):
            m = int(snap.route_maneuver[row])
            if m < 0 or row == snap.ego:
                continue
            aid = int(snap.ids[row])
            first.setdefault(aid, (float(snap.heading[row]), m))
            last[aid] = float(snap.heading[row])
    checked = 0
    for aid, (h0, m) in first.items():
        turn = (last[aid] - h0 + math.pi) % (2 * math.pi) - math.pi
        if abs(turn) < math.radians(60) and m != MANEUVER_INDEX["straight"]:
            continue  # did not finish its turn inside the window
        expected = "straight" if abs(turn) < math.radians(30) else ("left" if turn > 0 else "right")
        assert m == MANEUVER_INDEX[expected], (aid, m, math.degrees(turn))
        checked += 1
    assert checked >= 10


def test_road_map_of_ego_route(make_world, mixed_scenario) -> None:
    world = make_world(mixed_scenario())
    rm = world.road_map
    assert rm.ego_route.shape[0] >= 4
    # the ego route (south, left) starts south of the junction and ends west of it
    assert rm.ego_route[0, 1] < -50 and rm.ego_route[-1, 0] < -50
    seg = np.linalg.norm(np.diff(rm.ego_route, axis=0), axis=1).sum()
    assert 0 < rm.ego_stop_s_m < seg
    assert len(rm.crossings) == 4 and rm.stop_lines.shape == (8, 2, 2)
    names = [z.movement for z in rm.conflict_zones]
    assert "N->S" in names  # a permissive left crosses the opposing through traffic
    assert any(n.startswith("crossing") for n in names)
    assert all(rm.ego_stop_s_m - 5 < z.ego_s_m < seg for z in rm.conflict_zones)


def test_one_world_per_process(make_world, mixed_scenario) -> None:
    make_world(mixed_scenario())
    with pytest.raises(SimError, match="another SumoWorld is open"):
        make_world(mixed_scenario())


def test_ssm_output_written(make_world, red_light_scenario, tmp_path) -> None:
    out = tmp_path / "ssm.xml"
    world = make_world(red_light_scenario, ssm_output=out)
    world.reset(0)
    while not world.done:
        world.step(1.0)
    world.close()
    text = out.read_text()
    assert "<SSMLog" in text and 'ego="ego"' in text


def test_bad_turn_is_sim_error(make_world) -> None:
    from scenarios.spec import Ego, Network, NetworkType, Scenario

    scenario = Scenario(
        network=Network(type=NetworkType.TEE), ego=Ego(approach="south", turn="straight")
    )
    with pytest.raises(SimError, match="does not exist from approach 'south'"):
        make_world(scenario)
