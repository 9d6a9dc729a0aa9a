"""One World conformance suite, run over every backend (SUMO and highway-env).

Each check holds for any :class:`sim.worlds.base.World`: the protocol (reset, step, done,
close, context manager, one-line errors), the :class:`sim.types.Snapshot` contract (types,
dtypes, shapes, ranges, the ego row), time advancing by the scenario's step, determinism,
and the :class:`sim.types.RoadMap` contract. Backend-specific behaviour (SUMO's signals and
pedestrians, highway-env's vehicle classes ...) stays in ``tests/sim/worlds/<backend>/``.
Episodes are the presets shortened through ``scenario.episode.model_copy``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pytest

from predictors.base import KINDS, MANEUVERS
from scenarios.loader import load_scenario
from scenarios.spec import Scenario
from sim.errors import SimError
from sim.geometry.route import JUNCTION_RADIUS_M, Route, junction_span
from sim.types import KIND_INDEX, Collision, ConflictZone, RoadMap, Snapshot
from sim.worlds.base import World, make_world

PRESETS = {"sumo": "sumo_cross", "highway": "highway_intersection"}
WORLD_CLASSES = {"sumo": "SumoWorld", "highway": "HighwayWorld"}
SIGNAL_LETTERS = set("GgyrsuoO")  # SUMO's link states (Snapshot.ego_signal / signal_state)


@pytest.fixture(params=sorted(PRESETS))
def backend(request: pytest.FixtureRequest) -> str:
    return request.param


def short(backend: str, warmup_s: float = 5.0, duration_s: float = 3.0, **ego) -> Scenario:
    """The backend's preset with a short warm-up and episode (and ``ego`` field updates)."""
    preset = load_scenario(PRESETS[backend])
    episode = preset.episode.model_copy(update={"warmup_s": warmup_s, "duration_s": duration_s})
    update: dict = {"episode": episode}
    if ego:
        update["ego"] = preset.ego.model_copy(update=ego)
    return preset.model_copy(update=update)


def rollout(world: World, seed: int, accel: float = 0.0) -> list[Snapshot]:
    """``reset(seed)`` and every step until ``done``, at a constant ego command."""
    snaps = [world.reset(seed)]
    while not world.done:
        snaps.append(world.step(accel))
    return snaps


def check_snapshot(snap: Snapshot, scenario: Scenario, road_map: RoadMap) -> None:
    """Assert the Snapshot contract of ground truth (sim/types.py) on one snapshot."""
    assert isinstance(snap, Snapshot)
    snap.validate()
    n = snap.num_agents
    for name, dtype, shape in (
        ("ids", np.int64, (n,)),
        ("kind", np.int64, (n,)),
        ("xy", np.float64, (n, 2)),
        ("heading", np.float64, (n,)),
        ("speed", np.float64, (n,)),
        ("accel", np.float64, (n,)),
        ("size", np.float64, (n, 2)),
        ("route_maneuver", np.int64, (n,)),  # ground truth always knows (or says -1)
    ):
        arr = getattr(snap, name)
        assert isinstance(arr, np.ndarray), name
        assert arr.dtype == dtype and arr.shape == shape, (name, arr.dtype, arr.shape)
        assert np.all(np.isfinite(arr)), name
    assert isinstance(snap.t_s, float) and math.isfinite(snap.t_s)
    assert len(np.unique(snap.ids)) == n
    assert np.all((snap.kind >= 0) & (snap.kind < len(KINDS)))
    assert np.all(np.abs(snap.heading) <= math.pi + 1e-9)
    assert np.all(snap.speed >= 0.0)
    assert np.all(snap.size > 0.0)
    assert np.all((snap.route_maneuver >= -1) & (snap.route_maneuver < len(MANEUVERS)))
    assert isinstance(snap.ego, int) and -1 <= snap.ego < n
    assert isinstance(snap.collisions, tuple)
    for c in snap.collisions:
        assert isinstance(c, Collision) and c.collider != c.victim
        assert {c.collider_kind, c.victim_kind} <= set(KINDS)
        assert c.kind in ("vehicle", "pedestrian", "junction")
    m = snap.signal_state.shape[0]
    assert snap.signal_xy.shape == (m, 2) and snap.signal_state.shape == (m,)
    assert set(snap.signal_state.tolist()) <= SIGNAL_LETTERS
    assert snap.ego_signal == "" or snap.ego_signal in SIGNAL_LETTERS
    if snap.lane_of is not None:
        assert isinstance(snap.lane_of, Mapping)
        assert set(snap.lane_of) <= set(snap.ids.tolist())
        for lane, pos in snap.lane_of.values():
            assert lane in road_map.lane_ids and math.isfinite(pos)
    # every agent but the ego is within the radius of interest (measured to its centre, or
    # to its front as SUMO does: the centre is then at most half a length further)
    others = np.arange(n) != snap.ego
    dist = np.linalg.norm(snap.xy[others] - road_map.junction_center, axis=1)
    assert np.all(dist <= scenario.episode.radius_m + 0.5 * snap.size[others, 0] + 1e-6)


def same(a: Snapshot, b: Snapshot) -> bool:
    """Every field of two snapshots equal (arrays exactly)."""
    arrays = ("ids", "kind", "xy", "heading", "speed", "accel", "size", "route_maneuver")
    arrays += ("signal_xy", "signal_state")
    return (
        a.t_s == b.t_s
        and a.ego == b.ego
        and a.collisions == b.collisions
        and a.ego_signal == b.ego_signal
        and a.lane_of == b.lane_of
        and all(np.array_equal(getattr(a, f), getattr(b, f)) for f in arrays)
    )


def test_make_world_picks_the_backend_and_speaks_the_protocol(backend: str) -> None:
    scenario = short(backend, warmup_s=1.0, duration_s=0.5)
    world = make_world(scenario)
    try:
        assert isinstance(world, World) and type(world).__name__ == WORLD_CLASSES[backend]
        assert world.scenario is scenario and world.dt_s == scenario.episode.step_s
        with pytest.raises(SimError, match="reset"):
            world.step(0.0)
        with world as entered:
            assert entered is world
            first = world.reset(0)
            assert isinstance(first, Snapshot) and isinstance(world.road_map, RoadMap)
            assert not world.done
            with pytest.raises(SimError, match="finite"):
                world.step(math.nan)
            assert isinstance(world.step(None), Snapshot)  # None: no command (hold speed)
    finally:
        world.close()
    world.close()  # idempotent
    with pytest.raises(SimError, match="closed"):
        world.reset(0)


def test_time_advances_by_the_step_until_done(backend: str) -> None:
    scenario = short(backend, warmup_s=5.0, duration_s=3.0)
    ep = scenario.episode
    with make_world(scenario) as world:
        snaps = rollout(world, 1)
        assert world.done
        with pytest.raises(SimError, match="episode is over"):
            world.step(0.0)
        road_map = world.road_map
    assert len(snaps) == 1 + round(ep.duration_s / ep.step_s)
    assert snaps[0].t_s == pytest.approx(ep.warmup_s, abs=1e-9)
    assert snaps[-1].t_s == pytest.approx(ep.warmup_s + ep.duration_s, abs=1e-9)
    assert np.allclose(np.diff([s.t_s for s in snaps]), ep.step_s, rtol=0.0, atol=1e-9)
    assert sum(s.num_agents for s in snaps) > len(snaps)  # there is traffic besides the ego
    for snap in snaps:
        check_snapshot(snap, scenario, road_map)


def test_the_ego_row_starts_on_its_route_and_follows_the_command(backend: str) -> None:
    scenario = short(backend, warmup_s=3.0, duration_s=2.0)
    with make_world(scenario) as world:
        snap = world.reset(2)
        route = Route(world.road_map.ego_route)
        stop_s = world.road_map.ego_stop_s_m
        assert snap.has_ego and snap.ego_id == int(snap.ids[snap.ego])
        e = snap.ego
        assert snap.kind[e] == KIND_INDEX["car"]
        assert snap.route_maneuver[e] == MANEUVERS.index(scenario.ego.turn.value)
        # on its route, heading along it, its stop line ahead
        s, lateral, tangent = route.project(snap.xy[e : e + 1])
        assert abs(float(lateral[0])) < 0.1
        assert math.cos(float(snap.heading[e]) - float(tangent[0])) > math.cos(1e-3)
        assert float(s[0]) + 0.5 * float(snap.size[e, 0]) < stop_s
        # a command of a m/s^2 for k steps changes the speed by a * k * dt
        v0 = float(snap.speed[e])
        for _ in range(5):
            snap = world.step(1.0)
        assert snap.speed[snap.ego] == pytest.approx(v0 + 5 * world.dt_s, abs=1e-6)
        assert snap.accel[snap.ego] == pytest.approx(1.0, abs=1e-6)


def test_the_ego_front_starts_start_offset_m_before_its_stop_line(
    backend: str, request: pytest.FixtureRequest
) -> None:
    if backend == "highway":
        request.applymarker(
            pytest.mark.xfail(
                strict=True,
                reason="highway-env places the ego's centre, not its front, start_offset_m "
                "before the stop line (sim/worlds/highway/env.py insert_ego)",
            )
        )
    scenario = short(backend, warmup_s=1.0, duration_s=0.5)
    with make_world(scenario) as world:
        snap = world.reset(0)
        route = Route(world.road_map.ego_route)
        stop_s = world.road_map.ego_stop_s_m
    e = snap.ego
    front_s = float(route.project(snap.xy[e : e + 1])[0][0]) + 0.5 * float(snap.size[e, 0])
    assert stop_s - front_s == pytest.approx(scenario.ego.start_offset_m, abs=0.05)


def test_without_an_ego_no_row_and_no_route(backend: str) -> None:
    scenario = short(backend, warmup_s=2.0, duration_s=0.5, enabled=False)
    with make_world(scenario) as world:
        snaps = rollout(world, 0)
        road_map = world.road_map
    assert not any(s.has_ego for s in snaps)
    assert road_map.ego_route.shape == (0, 2) and road_map.ego_stop_s_m == math.inf
    assert road_map.conflict_zones == ()
    for snap in snaps:
        check_snapshot(snap, scenario, road_map)


def test_same_seed_same_episode_other_seed_other_traffic(backend: str) -> None:
    scenario = short(backend, warmup_s=10.0, duration_s=2.0)
    with make_world(scenario) as world:
        first = rollout(world, 7, accel=0.3)
        map_first = world.road_map
        other = rollout(world, 8, accel=0.3)
        again = rollout(world, 7, accel=0.3)  # after another seed: nothing leaks across resets
        map_again = world.road_map
    assert len(first) == len(again) and all(same(a, b) for a, b in zip(first, again, strict=True))
    assert not all(same(a, b) for a, b in zip(first, other, strict=True))
    for name in ("stop_lines", "ego_route", "junction_center"):
        assert np.array_equal(getattr(map_first, name), getattr(map_again, name))
    for a, b in zip(map_first.conflict_zones, map_again.conflict_zones, strict=True):
        assert (a.movement, a.ego_s_m, a.radius_m) == (b.movement, b.ego_s_m, b.radius_m)
        assert np.array_equal(a.center, b.center)


def test_road_map_fields(backend: str) -> None:
    scenario = short(backend, warmup_s=1.0, duration_s=0.5)
    with make_world(scenario) as world:
        world.reset(0)
        rm = world.road_map
    # lanes, their ids and widths, crossings, stop lines
    assert isinstance(rm.lanes, tuple) and len(rm.lanes) > 0
    for lane in (*rm.lanes, *rm.crossings):
        assert lane.dtype == np.float64 and lane.ndim == 2 and lane.shape[1] == 2
        assert lane.shape[0] >= 2 and np.all(np.isfinite(lane))
    assert len(rm.lane_ids) == len(rm.lanes) == len(set(rm.lane_ids))
    assert all(isinstance(i, str) for i in rm.lane_ids)
    assert len(rm.lane_widths) in (0, len(rm.lanes)) and all(w > 0 for w in rm.lane_widths)
    assert rm.stop_lines.dtype == np.float64 and rm.stop_lines.ndim == 3
    assert rm.stop_lines.shape[1:] == (2, 2) and rm.stop_lines.shape[0] > 0
    # the junction and its scalars
    assert rm.junction_center.shape == (2,) and rm.junction_center.dtype == np.float64
    assert np.all(np.isfinite(rm.junction_center))
    assert rm.radius_m == scenario.episode.radius_m
    assert rm.speed_limit_mps == pytest.approx(scenario.network.speed_limit_mps)
    # the ego route: from outside the junction, through it, out again
    route = rm.ego_route
    assert route.dtype == np.float64 and route.ndim == 2 and route.shape[1] == 2
    assert route.shape[0] >= 2 and np.all(np.isfinite(route))
    dist = np.linalg.norm(route - rm.junction_center, axis=1)
    assert dist[0] > JUNCTION_RADIUS_M and dist[-1] > JUNCTION_RADIUS_M
    assert dist.min() < JUNCTION_RADIUS_M
    r = Route(route)
    lo, hi = junction_span(r, rm, JUNCTION_RADIUS_M)
    assert 0.0 < lo < hi < r.length_m
    # its stop line: on the route, at one of the stop lines, before the junction's exit (a
    # crossing's zone may begin before it)
    assert 0.0 < rm.ego_stop_s_m < hi
    at_stop = route[np.argmin(np.abs(r.s - rm.ego_stop_s_m))]
    assert np.min(np.linalg.norm(rm.stop_lines.mean(axis=1) - at_stop, axis=1)) < 0.5
    # conflict zones: on the route where it says, inside the junction
    assert len(rm.conflict_zones) > 0  # both presets' ego turns left across traffic
    for z in rm.conflict_zones:
        assert isinstance(z, ConflictZone) and z.center.shape == (2,) and z.radius_m > 0
        s, lateral, _ = r.project(z.center[None])
        assert float(s[0]) == pytest.approx(z.ego_s_m, abs=1e-6) and abs(float(lateral[0])) < 1e-6
        assert np.linalg.norm(z.center - rm.junction_center) < JUNCTION_RADIUS_M
    # the lane graph, where the backend has one
    assert len(rm.lane_paths) == len(rm.lane_path_maneuvers)
    for path, maneuver in zip(rm.lane_paths, rm.lane_path_maneuvers, strict=True):
        assert len(path) >= 2 and set(path) <= set(rm.lane_ids)
        assert 0 <= maneuver < len(MANEUVERS)
