"""The sampling path against the straightforward versions it replaces: whole-traversal draws
against the step-by-step sampler, the fused world-frame decoder against decode + rotation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from predictors.base import TF
from predictors.pgp.features import build_batch, graph_tables, start_nodes
from predictors.pgp.model import PGPConfig, PGPNet
from predictors.pgp.sampling import decode_world, draw_paths, traversal_paths
from tests.predictors.pgp.test_predictor import scene

CFG = PGPConfig(hidden=16, decoder_hidden=24, samples=64, max_nodes=12, max_hops=3)


@pytest.fixture(scope="module")
def encoded(tiny_graph):
    net = PGPNet(CFG, members=3, seeds=[4, 5, 6])
    tables = graph_tables(tiny_graph, CFG)
    inp = scene(tiny_graph)
    batch = build_batch(tables, CFG, inp.hist, inp.valid, inp.kind)
    with torch.no_grad():
        enc = net.encode(batch, net.encode_nodes(tables.node_feats))
    return net, enc, inp


def test_enumerated_traversals_of_a_small_graph():
    # node 0 -> 1 (slot 0) or 2 (slot 1), 1 -> 2 (slot 0); 2 has no edge
    edges = np.array([[[1, 2], [2, -1], [-1, -1]]])
    paths = traversal_paths(edges, max_hops=2)
    e1 = 3
    got = set()
    for i in np.flatnonzero(paths.real[0].numpy()):
        n = int(paths.present[0, i].sum())
        steps = paths.step[0, i, :n].tolist()
        got.add(tuple((st // e1, st % e1) for st in steps))
        visit = set(np.flatnonzero(paths.visit[0, i].numpy()).tolist())
        assert visit == {0} | {st // e1 for st in steps} | (
            {int(edges[0, steps[-1] // e1, steps[-1] % e1])} if steps[-1] % e1 < 2 else set()
        )
    want = {
        ((0, 2),),  # end at once
        ((0, 0), (1, 2)),  # to 1, end
        ((0, 0), (1, 0)),  # to 1, to 2: max hops
        ((0, 1), (2, 2)),  # to 2, end
    }
    assert got == want and paths.real.shape == (1, 4)


def test_path_draws_follow_the_step_by_step_sampler(encoded, tiny_graph):
    net, enc, inp = encoded
    tables = graph_tables(tiny_graph, CFG)
    start = torch.from_numpy(start_nodes(tables, inp.hist, inp.kind))
    n = 20000
    with torch.no_grad():
        ref = net.sample_traversals(enc, n, torch.Generator().manual_seed(3))
        w = draw_paths(enc, tables.paths, start, n, torch.Generator().manual_seed(3))
    assert w.shape == ref.shape == (3, 3, n, CFG.max_nodes)
    assert (w[:, 2] == 0).all()  # the pedestrian is off the graph
    torch.testing.assert_close(w[:, :2].sum(-1), torch.ones(3, 2, n))
    bits = 2 ** torch.arange(CFG.max_nodes)
    paths = tables.paths
    for k in range(3):
        for b in range(2):
            # the exact law of the visited set, from the enumerated traversals
            st = int(start[b])
            lp = enc.log_pi[k, b].reshape(-1)
            prob = (lp[paths.step[st]] * paths.present[st]).sum(-1).exp() * paths.real[st]
            assert float(prob.sum()) == pytest.approx(1.0, abs=1e-5)
            keys = (paths.visit[st].long() * bits).sum(-1)
            uniq = torch.unique(keys[paths.real[st] > 0])
            exact = torch.stack([prob[keys == u].sum() for u in uniq])
            assert len(uniq) > 5  # several distinct traversals are likely
            for draws in ((w[k, b] > 0).long(), ref[k, b].long()):
                got = (draws * bits).sum(-1)
                assert torch.isin(got, uniq).all()
                freq = (got[:, None] == uniq).double().mean(0)
                # total variation; sampling noise about 0.012 at n = 20000
                assert 0.5 * (freq - exact.double()).abs().sum() < 0.03
            # a draw's weights are agg_w over its visited nodes, normalised
            one = w[k, b, 0]
            want = (one > 0) * enc.agg_w[k, b]
            torch.testing.assert_close(one, want / want.sum())


@pytest.mark.parametrize("chunk", [4, 10])
def test_world_decoder_equals_decode_then_rotate(encoded, chunk, monkeypatch):
    # chunks of 4 pairs (9 pairs: 4 + 4 + 1) and of 10 (all at once)
    monkeypatch.setattr("predictors.pgp.sampling.DECODE_ROWS", chunk * CFG.samples)
    net, enc, inp = encoded
    gen = torch.Generator().manual_seed(8)
    with torch.no_grad():
        visited = net.sample_traversals(enc, CFG.samples, gen)
        z = torch.randn(3, 3, CFG.samples, CFG.latent, generator=gen)
        local = net.decode(enc, visited, z).numpy().astype(np.float64)  # (K, B, S, TF, 2)
        weights = visited * enc.agg_w.unsqueeze(2)
        weights = weights / weights.sum(-1, keepdim=True).clamp(min=1e-12)
        now = inp.hist[:, -1].astype(np.float64)
        now[2, 2] = 2.1  # the pedestrian heads north-west: every sign of the rotation
        # the draws as their own traversals (P = S), each draw reading its own row
        idx = torch.arange(CFG.samples).expand(3, 3, -1)
        got = decode_world(net, enc, weights, idx, z, torch.from_numpy(now[:, :3]).float())
    c, s = np.cos(now[:, 2])[None, :, None, None], np.sin(now[:, 2])[None, :, None, None]
    want = np.stack(
        [
            c * local[..., 0] - s * local[..., 1] + now[None, :, None, None, 0],
            s * local[..., 0] + c * local[..., 1] + now[None, :, None, None, 1],
        ],
        axis=-1,
    )
    assert got.shape == (3, 3, CFG.samples, TF, 2)
    np.testing.assert_allclose(got.numpy(), want, rtol=0, atol=1e-4)


def test_decoding_per_traversal_equals_decoding_per_draw(encoded, tiny_graph):
    """The first layer's traversal part computed once per enumerated traversal and read by
    each draw gives the trajectories of decoding each draw's own weights."""
    from predictors.pgp.sampling import draw_traversals

    net, enc, inp = encoded
    tables = graph_tables(tiny_graph, CFG)
    start = torch.from_numpy(start_nodes(tables, inp.hist, inp.kind))
    now = torch.from_numpy(inp.hist[:, -1, :3]).float()
    with torch.no_grad():
        w, idx = draw_traversals(enc, tables.paths, start, CFG.samples, torch.Generator())
        per_draw = draw_paths(enc, tables.paths, start, CFG.samples, torch.Generator())
        z = torch.randn(3, 3, CFG.samples, CFG.latent, generator=torch.Generator())
        by_path = decode_world(net, enc, w, idx, z, now)
        own = torch.arange(CFG.samples).expand(3, 3, -1)
        by_draw = decode_world(net, enc, per_draw, own, z, now)
    assert w.shape[2] == tables.paths.step.shape[1] and len(torch.unique(idx[0, 0])) > 3
    torch.testing.assert_close(by_path, by_draw, rtol=0, atol=1e-4)


def test_encoding_skips_the_graph_for_agents_off_it(encoded, tiny_graph):
    """encode_agents: the agents on the graph get net.encode's values, the pedestrian (off
    the graph) its own code's decoder bias and zero policy and aggregation entries."""
    from predictors.pgp.model import lin
    from predictors.pgp.sampling import encode_agents

    net, enc, inp = encoded
    tables = graph_tables(tiny_graph, CFG)
    batch = build_batch(tables, CFG, inp.hist, inp.valid, inp.kind)
    assert batch.on_graph.tolist() == [True, True, False]
    with torch.no_grad():
        got = encode_agents(net, batch, net.encode_nodes(tables.node_feats))
        p = net.weights()
        base = lin(enc.h_a, p["dec.a"], p["dec.b"])
    for name in ("log_pi", "agg_w", "agg_v"):
        torch.testing.assert_close(getattr(got, name)[:, :2], getattr(enc, name)[:, :2])
        assert (getattr(got, name)[:, 2] == 0).all()
    torch.testing.assert_close(got.base, enc.base)
    torch.testing.assert_close(got.base[:, 2], base[:, 2])
    torch.testing.assert_close(got.h_a, enc.h_a)
