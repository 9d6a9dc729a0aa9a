"""SUMO-style lane conflict geometry on a constructed junction with known answers."""

from __future__ import annotations

import math

import numpy as np

from sim.metrics.ssm import merged_following_ttc, traced_after_entry, ttc_crossing, ttc_merging
from sim.metrics.ssm_lanes import LaneGraph
from sim.types import RoadMap

W = 3.2  # lane width, m


def graph() -> LaneGraph:
    """A 20 m junction: ``a`` goes north through x=0, ``b`` east through y=0 (perpendicular
    internal lanes ``:a``/``:b``), ``c`` turns in two parts (``:c1`` then ``:c2``, split by
    an internal junction) and crosses ``b``; ``d`` merges into ``a``'s exit lane; ``:e``
    leaves ``a_in`` for ``b_out`` (diverging from ``:a`` at their common start)."""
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
        ":e": [[0, -10], [10, 0]],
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
            ("a_in", ":e", "b_out"),
        ),
        lane_path_maneuvers=(0, 0, 1, 2, 3),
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


def test_movements_from_one_incoming_lane_diverge_and_lane_at():
    g = graph()
    a, e = ("a_in", ":a", "a_out"), ("a_in", ":e", "b_out")
    assert g.conflict(a, e, 1.8, 1.8) is None  # touching at the start is no crossing
    assert g.lane_at(a, 19.9) == "a_in" and g.lane_at(a, 20.1) == ":a"
    assert g.lane_at(a, 45.0) == "a_out" and g.lane_at(a, 1e3) == "a_out"


def test_sumo_rules_for_crossing_and_merging_ttc():
    def cross(de, ve, ae, df, vf, af):
        x = 1.8 + 4.5
        return float(ttc_crossing(de, de + x, ve, ae, df, df + x, vf, af))

    assert cross(10.0, 10.0, 0.0, 12.0, 10.0, 0.0) == 1.2  # foe follows: its d / v
    assert math.isnan(cross(10.0, 5.0, -2.0, 12.0, 5.0, -2.0))  # both stop short (6.25 m)
    # the ego stops short (entry inf: it follows), the foe stops inside its area (exit inf):
    # the follower never arrives, so no collision course
    assert math.isnan(cross(10.0, 5.0, -2.0, 12.0, 10.0, -3.9))
    assert cross(-1.0, 2.0, 0.0, -0.5, 2.0, 0.0) == 0.0  # both inside: SUMO's COLLISION
    # merging: constant speeds give a TTC, unless both brake to a stop before the merge
    assert math.isfinite(float(ttc_merging(10.0, 5.0, 4.5, 11.0, 5.0, 4.5)))
    assert math.isnan(float(ttc_merging(10.0, 5.0, 4.5, 11.0, 5.0, 4.5, -2.0, -2.0)))
    # past the merge point: following along the lanes; the ego's front 3 m past it, the foe's
    # 10 m before: gap 10 + 3 - 4.5 = 8.5 m, closing at 2 m/s
    assert float(merged_following_ttc(-3.0, 1.0, 4.5, 10.0, 3.0, 4.5)) == 4.25


def test_distances_are_traced_by_covered_distance_once_one_has_entered():
    """SUMO's updatePassedEncounter: after the first step with a front in its area, the
    entry distances only shrink by speed x step; a jump of the re-resolved distance (the
    foe changing lanes) no longer moves the conflict. Before that, they stay as given."""
    t = np.arange(5) * 0.1
    de = np.array([1.0, 0.5, -0.1, -0.6, -1.1])
    df = np.array([9.0, 8.0, 7.0, 9.5, 9.0])  # the foe changes lanes at step 3
    v_e, v_f = np.full(5, 5.0), np.full(5, 10.0)
    te, tf = traced_after_entry(t, de, df, v_e, v_f)
    assert np.allclose(te, de) and np.allclose(tf[:3], df[:3])
    assert np.allclose(tf[3:], [6.0, 5.0])
    same = traced_after_entry(t, de + 5.0, df, v_e, v_f)  # nobody in: unchanged
    assert np.allclose(same[0], de + 5.0) and np.allclose(same[1], df)
