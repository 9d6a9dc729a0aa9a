"""The C pass on its re-laid-out weights: the model's function, following weight changes."""

import numpy as np
import pytest
import torch

from predictors.data.synthetic import make_windows
from predictors.grip.fast.stacked import NativePass, native_kernels, prepare_weights
from predictors.grip.features import build_batch, to_world
from predictors.grip.model import GripConfig, GripNet
from predictors.grip.predictor import GripPredictor
from tests.fakes.predictors import SMALL
from tests.predictors.grip.reference import member_loop_forward


def _padded_batch(seed: int):
    w = make_windows(episodes=1, scenes_per_episode=3, agents=(5, 11), seed=seed)
    valid = w.valid.copy()
    valid[:, :3, :2] = False  # partial histories
    return build_batch(w.hist, valid, w.kind, w.agent_mask)


def _native(net: GripNet) -> NativePass:
    lib = native_kernels(net.cfg)
    assert lib is not None
    return NativePass(net, lib)


def test_native_pass_equals_member_loop_and_training_pass():
    b = _padded_batch(seed=7)
    net = GripNet(GripConfig(), members=5, seeds=[21, 22, 23, 24, 25])
    logits, traj, finite = _native(net)(b)
    with torch.no_grad():
        ref_logits, ref_local = member_loop_forward(net, b)
        tr_logits, tr_local = net(b)
    ref_traj = to_world(ref_local, b.origin, b.heading)
    ok = b.agent_ok
    assert bool(finite.all())
    torch.testing.assert_close(logits[:, ok], ref_logits[:, ok], atol=1e-5, rtol=0)
    torch.testing.assert_close(traj[:, ok], ref_traj[:, ok], atol=1e-5, rtol=1e-6)
    torch.testing.assert_close(logits, tr_logits, atol=1e-5, rtol=0)
    torch.testing.assert_close(traj, to_world(tr_local, b.origin, b.heading), atol=1e-5, rtol=1e-6)


def test_native_weights_follow_parameter_changes():
    b = _padded_batch(seed=8)
    net = GripNet(SMALL, members=2, seeds=[1, 2])
    fast = _native(net)
    before = fast(b)[1].clone()
    net.load_state(GripNet(SMALL, members=2, seeds=[3, 4]).state())
    after = fast(b)[1]
    with torch.no_grad():
        expect = to_world(net(b)[1], b.origin, b.heading)
    assert not torch.allclose(before, after)
    torch.testing.assert_close(after, expect, atol=1e-5, rtol=1e-6)


def test_prepared_weights_are_contiguous_and_cover_the_table():
    net = GripNet(SMALL, members=3, seeds=[1, 2, 3])
    w = prepare_weights(net)
    assert all(t.is_contiguous() and t.dtype == torch.float32 for t in w.values())
    assert w["gru.w"].shape == (3, SMALL.decoder_hidden + 1, 3 * SMALL.decoder_hidden)
    assert w["z.h0"].shape == (3, 4, SMALL.decoder_hidden)


@pytest.mark.parametrize("use_native", [True, False], ids=["C", "torch"])
def test_predictor_equals_the_model_forward(use_native):
    net = GripNet(SMALL, members=3, seeds=[4, 5, 6])
    pred = GripPredictor(net, use_native=use_native)
    w = make_windows(episodes=1, scenes_per_episode=2, agents=(4, 6), seed=1)
    out = pred.predict_scenes(w.hist, w.valid, w.kind, w.agent_mask)
    b = build_batch(w.hist, w.valid, w.kind, w.agent_mask)
    with torch.no_grad():
        logits, local = net(b)
    m = w.agent_mask
    np.testing.assert_allclose(out["probs"][:, m], torch.softmax(logits, -1)[:, m], atol=1e-6)
    world = to_world(local, b.origin, b.heading).numpy()
    np.testing.assert_allclose(out["traj"][:, m], world[:, m], atol=1e-4)
