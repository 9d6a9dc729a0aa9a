"""The lane graph of a constructed network: nodes, edges, matching, local graphs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from predictors.base import PredictorError
from predictors.pgp.lane_graph import build_lane_graph


def nodes_of(graph, lane: str) -> list[int]:
    return [i for i, lid in enumerate(graph.lane_ids) if lid == lane]


def test_vehicle_lanes_cut_into_pieces_of_about_20_m(tiny_graph):
    g = tiny_graph
    assert "WC_0" not in g.lane_ids  # the pedestrian-only lane is not in the graph
    for lane in ("WC_1", "WC_2", "CN_0", "CE_0"):
        ids = nodes_of(g, lane)
        poses = g.poses[ids]
        length = sum(np.hypot(*np.diff(p[:, :2], axis=0).T).sum() for p in poses)
        assert len(ids) == math.ceil(length / 20.0 - 1e-6)
        assert poses.shape[1:] == (20, 4)
        # consecutive pieces join, headings are unit vectors
        for a, b in zip(poses[:-1], poses[1:], strict=True):
            np.testing.assert_allclose(a[-1, :2], b[0, :2], atol=1e-4)
        np.testing.assert_allclose(np.hypot(poses[..., 2], poses[..., 3]), 1.0, atol=1e-5)
    assert any(lid.startswith(":C_") for lid in g.lane_ids)  # internal lanes are nodes


def test_successors_run_through_internal_lanes(tiny_graph):
    g = tiny_graph
    wc2 = nodes_of(g, "WC_2")
    assert g.succ[wc2[0], 0] == wc2[1] and g.succ[wc2[1], 0] == wc2[2]
    nxt = [int(v) for v in g.succ[wc2[-1]] if v >= 0]
    assert len(nxt) == 2 and all(g.lane_ids[v].startswith(":C_") for v in nxt)
    reached = {g.lane_ids[int(w)] for v in nxt for w in g.succ[v] if w >= 0}
    assert reached == {"CE_1", "CN_0"}  # straight on and the left turn from the left lane
    wc1 = nodes_of(g, "WC_1")
    via = [int(v) for v in g.succ[wc1[-1]] if v >= 0]
    assert {g.lane_ids[int(w)] for v in via for w in g.succ[v] if w >= 0} == {"CE_0"}
    last = nodes_of(g, "CE_0")[-1]
    assert (g.succ[last] < 0).all()  # the network ends there


def test_lateral_neighbours_are_the_parallel_pieces(tiny_graph):
    g = tiny_graph
    wc1, wc2 = nodes_of(g, "WC_1"), nodes_of(g, "WC_2")
    for a, b in zip(wc1, wc2, strict=True):
        assert [int(x) for x in g.lat[a] if x >= 0] == [b]
        assert [int(x) for x in g.lat[b] if x >= 0] == [a]
    assert (g.lat[nodes_of(g, "CN_0")] < 0).all()  # a one-lane edge has none


def test_match_uses_position_and_heading(tiny_graph):
    g = tiny_graph
    wc2 = nodes_of(g, "WC_2")
    y = float(g.poses[wc2[1], 10, 1])
    xy = np.array([[-30.0, y], [-30.0, y], [-30.0, y + 20.0]])
    got = g.match(xy, np.array([0.0, math.pi, 0.0]))
    assert got[0] == wc2[1]
    assert got[1] == -1  # against the direction of travel
    assert got[2] == -1  # 20 m off the lane
    assert g.match(np.array([[-30.0, y]]), None)[0] == wc2[1]


def test_local_graphs_are_breadth_first_balls(tiny_graph):
    g = tiny_graph
    nodes, edges = g.balls(max_nodes=8, max_hops=2)
    start = nodes_of(g, "WC_2")[1]
    ball = [int(v) for v in nodes[start] if v >= 0]
    assert ball[0] == start and len(ball) == len(set(ball))
    out = g.out_edges
    for i, u in enumerate(ball):
        for slot, local in enumerate(edges[start, i]):
            if local >= 0:
                assert ball[local] == out[u, slot]
            elif out[u, slot] >= 0:
                assert out[u, slot] not in ball  # an edge leaving the ball
    # within two hops of the middle piece of WC_2: its successor, lateral, and theirs
    assert nodes_of(g, "WC_2")[2] in ball and nodes_of(g, "WC_1")[1] in ball


def test_bad_files_are_one_line_errors(tmp_path):
    with pytest.raises(PredictorError, match="no such SUMO network"):
        build_lane_graph(tmp_path / "missing.net.xml")
    bad = tmp_path / "bad.net.xml"
    bad.write_text("<net>")
    with pytest.raises(PredictorError, match="cannot read"):
        build_lane_graph(bad)
