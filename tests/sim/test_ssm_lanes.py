"""SUMO-style lane conflict geometry on a constructed junction with known answers."""

from __future__ import annotations

import math

import numpy as np

from sim.ssm_lanes import LaneGraph
from sim.state import RoadMap

W = 3.2  # lane width, m


def graph() -> LaneGraph:
    """A 20 m junction: ``a`` goes north through x=0, ``b`` east through y=0 (perpendicular
    internal lanes ``:a``/``:b``), ``c`` turns in two parts (``:c1`` then ``:c2``, split by
    an internal junction) and crosses ``b``; ``d`` merges into ``a``'s exit lane."""
    lanes = {
        "a_in": [[0, -30], [0, -10]],
        ":a": [[0, -10], [0, 10]],
        "a_out": [[0, 10], [0, 30]],
        "b_in": [[-30, 0], [-10, 0]],
        ":b": [[-10, 0], [10, 0]],
        "b_out": [[10, 0], [30, 0]],
        "c_in": [[5, -30], [5, -10]],
        ":c1": [[5, -10], [5, -4]],
        ":c2": [[5, -4], [5, 10]],
        "d_in": [[-30, 5], [-10, 5]],
        ":d": [[-10, 5], [0, 10]],
    }
    road = RoadMap(
        lanes=tuple(np.asarray(v, float) for v in lanes.values()),
        lane_ids=tuple(lanes),
        crossings=(),
        stop_lines=np.zeros((0, 2, 2)),
        ego_route=np.zeros((0, 2)),
        ego_stop_s_m=math.inf,
        conflict_zones=(),
        junction_center=np.zeros(2),
        radius_m=50.0,
        speed_limit_mps=13.9,
        lane_widths=(W,) * len(lanes),
        lane_paths=(
            ("a_in", ":a", "a_out"),
            ("b_in", ":b", "b_out"),
            ("c_in", ":c1", ":c2", "a_out"),
            ("d_in", ":d", "a_out"),
        ),
        lane_path_maneuvers=(0, 0, 1, 2),
    )
    g = LaneGraph.of(road)
    assert g is not None
    return g


def test_perpendicular_crossing_entry_is_half_the_foe_width_before_the_point():
    g = graph()
    c = g.conflict(("a_in", ":a", "a_out"), ("b_in", ":b", "b_out"), 1.8, 2.0)
    assert c.kind == "cross"
    # crossing 10 m into :a; conflict size = W at 90 deg: 10 - W/2 + (W - 2.0)/2 = 10 - 1.0
    assert math.isclose(c.ego_s, 20.0 + 10.0 - 1.0)
    assert math.isclose(c.foe_s, 20.0 + 10.0 - 0.9)  # the ego is 1.8 m wide


def test_second_part_of_a_split_movement_conflicts_at_the_internal_junction():
    g = graph()
    c = g.conflict(("c_in", ":c1", ":c2", "a_out"), ("b_in", ":b", "b_out"), 1.8, 1.8)
    # :c2 crosses :b at y=0, but SUMO puts the conflict at the start of :c2 (6 m in)
    assert math.isclose(c.ego_s, 20.0 + 6.0 + 0.5 * (W - 1.8))
    assert math.isclose(c.foe_s, 20.0 + 15.0 - 0.5 * W + 0.5 * (W - 1.8))


def test_merge_at_the_common_exit_lane_and_path_resolution():
    g = graph()
    c = g.conflict(("a_in", ":a", "a_out"), ("d_in", ":d", "a_out"), 1.8, 1.8)
    assert c.kind == "merge" and math.isclose(c.ego_s, 40.0)
    assert math.isclose(c.foe_s, 20.0 + math.hypot(10, 5))
    assert g.conflict(("a_in", ":a", "a_out"), ("a_in", ":a", "a_out"), 1.8, 1.8) is None
    assert g.resolve("c_in", 1, None) == ("c_in", ":c1", ":c2", "a_out")
    assert g.resolve("c_in", 0, None) is None  # no straight movement from c_in
    assert g.resolve("a_out", 0, ("c_in", ":c1", ":c2", "a_out"))[0] == "c_in"  # kept
    assert math.isclose(g.offset(("c_in", ":c1", ":c2", "a_out"), ":c2"), 26.0)
