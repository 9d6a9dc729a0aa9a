import numpy as np
import torch

from predictors.data.synthetic import make_windows
from predictors.grip.fast.stacked import StackedForward
from predictors.grip.features import build_batch, to_world
from predictors.grip.model import GripConfig, GripNet
from predictors.grip.predictor import GripPredictor, member_loop_forward
from tests.fakes.predictors import SMALL


def _padded_batch(seed: int):
    w = make_windows(episodes=1, scenes_per_episode=3, agents=(5, 11), seed=seed)
    valid = w.valid.copy()
    valid[:, :3, :2] = False  # partial histories
    return build_batch(w.hist, valid, w.kind, w.agent_mask)


def test_stacked_inference_equals_member_loop_and_training_pass():
    b = _padded_batch(seed=7)
    net = GripNet(GripConfig(), members=5, seeds=[21, 22, 23, 24, 25])
    logits, traj = StackedForward(net)(b)
    with torch.no_grad():
        ref_logits, ref_local = member_loop_forward(net, b)
        tr_logits, tr_local = net(b)
    ref_traj = to_world(ref_local, b.origin, b.heading)
    ok = b.agent_ok
    torch.testing.assert_close(logits[:, ok], ref_logits[:, ok], atol=1e-5, rtol=0)
    torch.testing.assert_close(traj[:, ok], ref_traj[:, ok], atol=1e-5, rtol=1e-6)
    torch.testing.assert_close(logits, tr_logits, atol=1e-5, rtol=0)
    torch.testing.assert_close(traj, to_world(tr_local, b.origin, b.heading), atol=1e-5, rtol=1e-6)


def test_stacked_weights_follow_parameter_changes():
    b = _padded_batch(seed=8)
    net = GripNet(SMALL, members=2, seeds=[1, 2])
    fast = StackedForward(net)
    before = fast(b)[1].clone()
    net.load_state(GripNet(SMALL, members=2, seeds=[3, 4]).state())
    after = fast(b)[1]
    with torch.no_grad():
        expect = to_world(net(b)[1], b.origin, b.heading)
    assert not torch.allclose(before, after)
    torch.testing.assert_close(after, expect, atol=1e-5, rtol=1e-6)


def test_predictor_uses_one_stacked_pass_per_call():
    net = GripNet(SMALL, members=3, seeds=[4, 5, 6])
    pred = GripPredictor(net)
    w = make_windows(episodes=1, scenes_per_episode=2, agents=(4, 6), seed=1)
    out = pred.predict_scenes(w.hist, w.valid, w.kind, w.agent_mask)
    b = build_batch(w.hist, w.valid, w.kind, w.agent_mask)
    with torch.no_grad():
        logits, local = net(b)
    m = w.agent_mask
    np.testing.assert_allclose(out["probs"][:, m], torch.softmax(logits, -1)[:, m], atol=1e-6)
    world = to_world(local, b.origin, b.heading).numpy()
    np.testing.assert_allclose(out["traj"][:, m], world[:, m], atol=1e-4)
