"""PGPPredictor: shapes, seeded determinism, unified clustering, fallback, checkpoints."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from predictors.base import KINDS, TF, TH, PredictionInput, PredictorError
from predictors.pgp.checkpoint import load_predictor, save_checkpoint
from predictors.pgp.features import build_batch, graph_tables, start_nodes, true_paths
from predictors.pgp.model import PGPConfig, PGPNet
from predictors.pgp.predictor import PGPPredictor

CFG = PGPConfig(hidden=16, decoder_hidden=16, samples=40, clusters=10, max_nodes=12, max_hops=3)


def scene(graph) -> PredictionInput:
    """Two cars driving east on the two WC lanes, a pedestrian beside the road."""
    hist = np.zeros((3, TH, 4), np.float32)
    t = np.arange(TH) - (TH - 1)
    for i, lane in enumerate(("WC_1", "WC_2")):
        y = float(graph.poses[graph.lane_ids.index(lane), 0, 1])
        hist[i, :, 0] = -30.0 + 5.0 * t * 0.5 * 2  # 5 m/s
        hist[i, :, 1] = y
        hist[i, :, 3] = 5.0
    hist[2, :, 0] = -20.0
    hist[2, :, 1] = -9.0
    hist[2, :, 2] = np.pi / 2
    kind = np.array([KINDS.index("car"), KINDS.index("car"), KINDS.index("pedestrian")])
    return PredictionInput(hist, np.ones((3, TH), bool), kind, np.array([4, 5, 6]))


@pytest.fixture(scope="module")
def predictor(tiny_graph):
    return PGPPredictor(PGPNet(CFG, members=3, seeds=[1, 2, 3]), tiny_graph)


def test_shapes_and_contract(predictor, tiny_graph):
    inp = scene(tiny_graph)
    p = predictor.predict(inp)
    p.validate()
    assert p.probs.shape == (3, 3, 10) and p.traj.shape == (3, 3, 10, TF, 2)
    assert p.samples.shape == (3, 3, 40, TF, 2)
    assert p.mode_names is None and not p.has_maneuvers
    np.testing.assert_allclose(p.probs.sum(-1), 1.0, atol=1e-6)
    assert p.valid.all() and np.array_equal(p.ids, inp.ids)
    assert predictor.inference.startswith("torch/")
    # the modes are the cluster means of the samples, near the agents (world frame)
    assert np.abs(p.traj[:, 0, :, 0, 0] - (-30.0)).max() < 10.0


def test_seeded_determinism(predictor, tiny_graph):
    inp = scene(tiny_graph)
    a, b = predictor.predict(inp), predictor.predict(inp)
    assert np.array_equal(a.traj, b.traj) and np.array_equal(a.probs, b.probs)
    other = predictor.with_options(seed=1).predict(inp)
    assert not np.array_equal(a.samples, other.samples)


def test_unified_clustering_pools_the_members(predictor, tiny_graph):
    inp = scene(tiny_graph)
    u = predictor.with_options(unified=True).predict(inp)
    u.validate()
    assert u.probs.shape == (1, 3, 10) and u.samples.shape == (1, 3, 3 * 40, TF, 2)
    per = predictor.predict(inp)
    pooled = per.samples.transpose(1, 0, 2, 3, 4).reshape(3, -1)
    np.testing.assert_array_equal(np.sort(u.samples.reshape(3, -1)), np.sort(pooled))


def test_pedestrians_use_the_off_map_fallback(predictor, tiny_graph):
    inp = scene(tiny_graph)
    start = start_nodes(graph_tables(tiny_graph, CFG), inp.hist, inp.kind)
    assert start[0] >= 0 and start[1] >= 0 and start[2] == -1
    p = predictor.predict(inp)
    assert np.isfinite(p.traj[:, 2]).all() and p.valid[2]


def test_non_finite_input_marks_the_agent_invalid(predictor, tiny_graph):
    inp = scene(tiny_graph)
    hist = inp.hist.copy()
    hist[1, -1, 0] = np.nan
    p = predictor.predict(PredictionInput(hist, inp.valid, inp.kind, inp.ids))
    assert p.valid.tolist() == [True, False, True]
    assert np.isfinite(p.traj).all()


def test_unbound_predictor_refuses(tiny_graph):
    bare = PGPPredictor(PGPNet(CFG, members=1))
    with pytest.raises(PredictorError, match="no lane graph"):
        bare.predict(scene(tiny_graph))


def test_checkpoint_round_trip(predictor, tiny_graph, tiny_net, tmp_path):
    save_checkpoint(predictor.net, tmp_path / "pgp")
    loaded = load_predictor(tmp_path / "pgp", tiny_net)
    inp = scene(tiny_graph)
    assert np.array_equal(loaded.predict(inp).traj, predictor.predict(inp).traj)
    cfg = json.loads((tmp_path / "pgp" / "config.json").read_text())
    cfg["arch"]["hidden"] = 99
    (tmp_path / "pgp" / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(PredictorError, match="shape"):
        load_predictor(tmp_path / "pgp")


def test_true_path_follows_the_lane(tiny_graph):
    tables = graph_tables(tiny_graph, CFG)
    g = tiny_graph
    y = float(g.poses[g.lane_ids.index("WC_2"), 0, 1])
    hist = np.zeros((2, TH, 4))
    hist[:, -1] = [-30.0, y, 0.0, 10.0]
    fut = np.zeros((2, TF, 2))
    fut[0, :, 0] = -30.0 + 3.0 * np.arange(1, TF + 1)  # 18 m ahead: into the next piece
    fut[0, :, 1] = y
    fut[1] = [-30.0, y]  # standing still
    start = start_nodes(tables, hist, np.zeros(2, np.int64))
    paths = true_paths(tables, CFG, hist, fut, start)
    local = tables.nodes[start[0]]
    on_path = [int(local[i]) for i in np.flatnonzero(paths.visited[0])]
    wc2 = [i for i, lid in enumerate(g.lane_ids) if lid == "WC_2"]
    assert on_path == [wc2[1], wc2[2]]
    assert paths.mask[0].tolist() == [True, True, False, False]
    e = tables.edge_slots
    assert paths.action[0, 0] == 0 and paths.action[0, 1] == e  # successor, then end
    assert paths.mask[1].tolist() == [True, False, False, False] and paths.action[1, 0] == e


def test_policy_rows_are_distributions(predictor, tiny_graph):
    inp = scene(tiny_graph)
    tables = graph_tables(tiny_graph, CFG)
    batch = build_batch(tables, CFG, inp.hist, inp.valid, inp.kind)
    with torch.no_grad():
        enc = predictor.net.encode(batch, predictor.net.encode_nodes(tables.node_feats))
    torch.testing.assert_close(enc.log_pi.exp().sum(-1), torch.ones(enc.log_pi.shape[:-1]))


def test_traversal_draws_follow_the_policy(tiny_graph):
    from dataclasses import replace

    cfg = replace(CFG, max_hops=1)
    net = PGPNet(cfg, members=1, seeds=[5])
    tables = graph_tables(tiny_graph, cfg)
    inp = scene(tiny_graph)
    batch = build_batch(tables, cfg, inp.hist[:1], inp.valid[:1], inp.kind[:1])
    with torch.no_grad():
        enc = net.encode(batch, net.encode_nodes(tables.node_feats))
        visited = net.sample_traversals(enc, 4000, torch.Generator().manual_seed(0))
    probs = enc.log_pi[0, 0, 0].exp()  # the start node's actions
    edges = batch.edges[0, 0]
    for slot, target in enumerate(edges.tolist()):
        if target >= 0:
            share = visited[0, 0, :, target].mean()
            assert abs(float(share) - float(probs[slot])) < 0.03
    ended = (visited[0, 0].sum(-1) == 1).float().mean()
    assert abs(float(ended) - float(probs[-1])) < 0.03
