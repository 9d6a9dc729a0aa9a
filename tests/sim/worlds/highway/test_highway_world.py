"""HighwayWorld: vehicle classes, frame convention, ego command and crashes, unsupported networks.

The checks every World passes (protocol, snapshot types and shapes, time, determinism, road
map fields) are in ``tests/sim/worlds/test_conformance.py``; these are highway-env's own.
"""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.spec import Scenario
from sim.errors import SimError
from sim.types import KIND_INDEX
from sim.worlds.highway import EGO_ACCEL_LIMIT_MPS2, HighwayWorld


def _scenario(**sections) -> Scenario:
    base = {
        "backend": "highway",
        "network": {"speed_limit_mps": 10.0},
        "demand": {
            "flow_vph": 600.0,
            "mix": {
                "car": 0.8,
                "truck": 0.2,
                "bus": 0.0,
                "motorcycle": 0.0,
                "bicycle": 0.0,
                "pedestrian": 0.0,
            },
        },
        "episode": {"warmup_s": 8.0, "duration_s": 6.0},
    }
    base.update(sections)
    return Scenario(**base)


def _rollout(world: HighwayWorld, seed: int, accel: float = 0.0):
    snaps = [world.reset(seed)]
    while not world.done:
        snaps.append(world.step(accel))
    return snaps


def test_cars_and_trucks_with_their_sizes_and_no_stop_maneuver():
    with HighwayWorld(_scenario()) as world:
        snaps = _rollout(world, seed=1)
    for snap in snaps:
        assert snap.has_ego  # departs right after the warm-up
        assert set(snap.kind.tolist()) <= {KIND_INDEX["car"], KIND_INDEX["truck"]}
        assert set(snap.route_maneuver.tolist()) <= {0, 1, 2}
    trucks = np.concatenate([s.kind == KIND_INDEX["truck"] for s in snaps])
    sizes = np.concatenate([s.size for s in snaps])
    assert trucks.any() and np.all(sizes[trucks, 0] >= 7.5) and np.all(sizes[~trucks, 0] == 5.0)


def test_two_worlds_in_one_process_give_the_same_episode():
    # unlike SUMO (one instance per process), two highway worlds can be open at once: neither
    # may draw from state the other one changes
    scenario = _scenario()
    with HighwayWorld(scenario) as a, HighwayWorld(scenario) as b:
        run_a = _rollout(a, 7, 0.5)
        _rollout(b, 8, 0.5)
        run_b = _rollout(b, 7, 0.5)
    for sa, sb in zip(run_a, run_b, strict=True):
        assert np.array_equal(sa.ids, sb.ids) and np.array_equal(sa.xy, sb.xy)
        assert np.array_equal(sa.speed, sb.speed) and np.array_equal(sa.heading, sb.heading)


def test_ego_starts_on_its_approach_heading_north_and_left_turn_is_ccw():
    scenario = _scenario(
        demand={"flow_vph": 0.0},
        ego={"approach": "south", "turn": "left", "target_speed_mps": 8.0, "start_offset_m": 30},
        episode={"warmup_s": 0.0, "duration_s": 12.0},
    )
    with HighwayWorld(scenario) as world:
        world.reset(0)
        first = world.step(0.0)
        traj = [first] + [world.step(0.0) for _ in range(110)]
    e0 = first.ego
    assert first.xy[e0, 1] < -20.0 and first.xy[e0, 0] > 0.0  # south arm, right-hand lane
    assert first.heading[e0] == pytest.approx(np.pi / 2, abs=1e-3)
    headings = np.unwrap([s.heading[s.ego] for s in traj])
    assert headings[-1] - headings[0] == pytest.approx(np.pi / 2, abs=0.15)  # CCW quarter turn
    end = traj[-1].xy[traj[-1].ego]
    assert end[0] < -20.0  # left from the south is west
    speeds = [s.speed[s.ego] for s in traj]
    assert np.allclose(speeds, 8.0, atol=1e-6)  # zero command holds the speed


def test_ego_accel_command_is_applied_and_clamped_and_never_reverses():
    scenario = _scenario(demand={"flow_vph": 0.0}, episode={"warmup_s": 0.0, "duration_s": 5.0})
    with HighwayWorld(scenario) as world:
        world.reset(0)
        v0 = world.step(0.0)
        v1 = world.step(2.0)
        assert v1.speed[v1.ego] - v0.speed[v0.ego] == pytest.approx(0.2, abs=1e-9)
        assert v1.accel[v1.ego] == pytest.approx(2.0)
        hard = world.step(-100.0)  # clamped to the limit
        assert v1.speed[v1.ego] - hard.speed[hard.ego] == pytest.approx(
            EGO_ACCEL_LIMIT_MPS2 * 0.1, abs=1e-9
        )
        for _ in range(20):
            snap = world.step(-EGO_ACCEL_LIMIT_MPS2)
        assert snap.speed[snap.ego] == 0.0
        start = snap.xy[snap.ego].copy()
        snap = world.step(-EGO_ACCEL_LIMIT_MPS2)
        assert np.allclose(snap.xy[snap.ego], start)
        with pytest.raises(SimError, match="finite"):
            world.step(float("nan"))
    assert HighwayWorld.action_of(4.5)[0] == pytest.approx(0.5)


def test_ego_driven_hard_into_the_priority_road_crashes_and_is_reported():
    scenario = _scenario(
        demand={"flow_vph": 1000.0, "flow_scale": {"south": 0.0, "north": 0.0}},
        ego={"turn": "straight", "target_speed_mps": 8.0, "start_offset_m": 40.0},
        episode={"warmup_s": 10.0, "duration_s": 10.0},
    )
    with HighwayWorld(scenario) as world:
        world.reset(0)
        ego_collisions = []
        while not world.done:
            snap = world.step(3.0)
            ego_collisions += [c for c in snap.collisions if c.involves(snap.ego_id)]
            if ego_collisions:
                break
        assert ego_collisions, "the ego ran into the cross traffic without a reported crash"
        crash = ego_collisions[0]
        assert crash.kind == "vehicle" and crash.collider != crash.victim
        other = crash.victim if crash.collider == snap.ego_id else crash.collider
        assert snap.index_of(other) >= 0
        assert np.linalg.norm(snap.xy[snap.index_of(other)] - snap.xy[snap.ego]) < 8.0
        assert world.env.vehicle.crashed
        later = world.step(0.0)  # the same crash is not reported twice
        assert not any(
            c.involves(snap.ego_id) and other in (c.collider, c.victim) for c in later.collisions
        )


def test_ego_absent_until_departure():
    late = _scenario(ego={"depart_s": 1.0}, episode={"warmup_s": 2.0, "duration_s": 3.0})
    with HighwayWorld(late) as world:
        snaps = _rollout(world, 0)
    assert [s.has_ego for s in snaps[:10]] == [False] * 10
    assert all(s.has_ego for s in snaps[10:])  # from t = warm-up + depart_s = 3.0 s
    assert snaps[10].t_s == pytest.approx(3.0)


def test_unsupported_networks_are_one_line_errors():
    with pytest.raises(SimError, match="network.type = 'tee'"):
        HighwayWorld(Scenario(backend="highway", network={"type": "tee"}))
    with pytest.raises(SimError, match="network.lanes = 2"):
        HighwayWorld(Scenario(backend="highway", network={"lanes": 2}))
