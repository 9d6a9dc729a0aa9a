import numpy as np
import torch

from predictors.base import PredictionInput, Predictor
from predictors.grip.features import build_batch
from predictors.grip.model import GripConfig, GripNet
from predictors.grip.predictor import GripPredictor
from tests.fakes.predictors import scene_input
from tests.predictors.grip.reference import member_loop_forward


def test_batched_ensemble_equals_member_loop():
    inp = scene_input(12, seed=2)
    net = GripNet(GripConfig(), members=5, seeds=[11, 12, 13, 14, 15])
    b = build_batch(inp.hist[None], inp.valid[None], inp.kind[None])
    with torch.no_grad():
        logits, traj = net(b)
        ref_logits, ref_traj = member_loop_forward(net, b)
    torch.testing.assert_close(logits[:, 0], ref_logits[:, 0], atol=1e-5, rtol=0)
    torch.testing.assert_close(traj[:, 0], ref_traj[:, 0], atol=1e-5, rtol=1e-6)


def test_member_view_equals_slice_of_the_ensemble():
    inp = scene_input(6)
    net = GripNet(GripConfig(), members=3, seeds=[1, 2, 3])
    full = GripPredictor(net).predict(inp)
    one = GripPredictor(net.member(1)).predict(inp)
    np.testing.assert_allclose(one.traj[0], full.traj[1], atol=1e-5)
    np.testing.assert_allclose(one.probs[0], full.probs[1], atol=1e-6)


def test_predict_protocol_and_shapes():
    inp = scene_input(7)
    pred = GripPredictor(GripNet(GripConfig(), members=5))
    assert isinstance(pred, Predictor)
    out = pred.predict(inp)
    out.validate()
    assert out.num_members == 5 and out.num_agents == 7 and out.valid.all()
    np.testing.assert_allclose(out.probs.sum(-1), 1.0, atol=1e-5)
    np.testing.assert_array_equal(out.ids, inp.ids)


def test_non_finite_input_marks_only_that_agent_invalid():
    inp = scene_input(6, seed=1)
    pred = GripPredictor(GripNet(GripConfig(), members=2, seeds=[3, 4]))
    hist = inp.hist.copy()
    hist[2, 4, 1] = np.nan
    hist[4, 5, 3] = np.inf
    bad = PredictionInput(hist=hist, valid=inp.valid, kind=inp.kind, ids=inp.ids)
    out = pred.predict(bad)
    assert out.valid.tolist() == [True, True, False, True, False, True]
    assert np.isfinite(out.traj).all() and np.isfinite(out.probs).all()
    np.testing.assert_allclose(out.probs[:, 2], 0.25)
    # The others do not see the bad agents; compare with the scene without them.
    keep = np.array([0, 1, 3, 5])
    ref = pred.predict(
        PredictionInput(
            hist=inp.hist[keep], valid=inp.valid[keep], kind=inp.kind[keep], ids=inp.ids[keep]
        )
    )
    np.testing.assert_allclose(out.traj[:, keep], ref.traj, atol=1e-4)


def test_empty_scene():
    inp = scene_input(3)
    empty = PredictionInput(
        hist=inp.hist[:0], valid=inp.valid[:0], kind=inp.kind[:0], ids=inp.ids[:0]
    )
    out = GripPredictor(GripNet(GripConfig(), members=2)).predict(empty)
    assert out.probs.shape == (2, 0, 4) and out.traj.shape == (2, 0, 4, 6, 2)
