"""The RoadMap of highway-env's intersection in the world frame."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.spec import Scenario
from sim.worlds.highway import HighwayWorld
from sim.worlds.highway.roadmap import arc_length, project_s, to_world_heading


def _road_map(**ego):
    scenario = Scenario(
        backend="highway",
        ego=ego,
        demand={"flow_vph": 0.0},
        episode={"warmup_s": 0.0, "duration_s": 1.0, "radius_m": 55.0},
    )
    with HighwayWorld(scenario) as world:
        world.reset(0)
        return world.road_map


def test_lanes_stop_lines_and_scalars():
    rm = _road_map(approach="south", turn="left")
    assert len(rm.lanes) == len(rm.lane_ids) == 20  # 4 x (approach, 3 turns, exit)
    assert all(lane.ndim == 2 and lane.shape[1] == 2 and len(lane) >= 2 for lane in rm.lanes)
    assert rm.stop_lines.shape == (4, 2, 2)
    centres = rm.stop_lines.mean(axis=1)
    dist = np.linalg.norm(centres, axis=1)
    assert np.allclose(dist, dist[0]) and 5.0 < dist[0] < 20.0  # at the junction's edge
    assert np.allclose(rm.junction_center, 0.0) and rm.radius_m == 55.0
    assert rm.speed_limit_mps == pytest.approx(13.89) and rm.crossings == ()


def test_ego_route_goes_from_the_south_to_the_west_through_its_stop_line():
    rm = _road_map(approach="south", turn="left")
    route = rm.ego_route
    assert route[0, 1] < -90.0 and route[-1, 0] < -90.0  # south arm -> west arm
    assert np.all(np.linalg.norm(np.diff(route, axis=0), axis=1) > 0)
    s = arc_length(route)
    stop_point = route[np.searchsorted(s, rm.ego_stop_s_m)]
    south_stop = rm.stop_lines[np.argmin(rm.stop_lines.mean(axis=1)[:, 1])]
    assert np.linalg.norm(stop_point - south_stop.mean(axis=0)) < 1.0


def test_conflict_zones_for_an_unprotected_left_turn():
    rm = _road_map(approach="south", turn="left")
    zones = rm.conflict_zones
    movements = {z.movement for z in zones}
    # the ego's left turn crosses both priority streams and the oncoming straight
    assert {"W->E", "E->W", "N->S"} <= movements
    assert "S->N" not in movements  # its own approach is not a conflict
    s_values = [z.ego_s_m for z in zones]
    assert s_values == sorted(s_values)
    for z in zones:
        assert rm.ego_stop_s_m - 1.0 <= z.ego_s_m <= rm.ego_stop_s_m + 40.0
        assert project_s(rm.ego_route, z.center) == pytest.approx(z.ego_s_m)
    right = _road_map(approach="south", turn="right").conflict_zones
    assert len(right) < len(zones)  # a right turn crosses fewer movements


def test_heading_conversion_wraps_and_mirrors():
    assert to_world_heading(np.pi / 2) == pytest.approx(-np.pi / 2)
    assert to_world_heading(-np.pi / 2) == pytest.approx(np.pi / 2)
    assert to_world_heading(3 * np.pi) == pytest.approx(np.pi)
    assert to_world_heading(0.0) == pytest.approx(0.0)
