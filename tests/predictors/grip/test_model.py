import numpy as np
import torch

from predictors.base import TF, Z
from predictors.grip.features import build_batch
from predictors.grip.model import GripConfig, GripNet, count_flops, param_shapes
from predictors.grip.predictor import GripPredictor
from tests.fakes.predictors import SMALL, scene_input, transform_input


def test_forward_shapes_and_decoding_one_maneuver():
    inp = scene_input(6)
    net = GripNet(SMALL, members=2)
    b = build_batch(inp.hist[None], inp.valid[None], inp.kind[None])
    logits, traj = net(b)
    assert logits.shape == (2, 1, 6, Z) and traj.shape == (2, 1, 6, Z, TF, 2)
    z = torch.tensor([[[0, 1, 2, 3, 0, 1]]])
    _, one = net(b, z=z)
    assert one.shape == (2, 1, 6, 1, TF, 2)
    for i, zi in enumerate(z[0, 0].tolist()):
        torch.testing.assert_close(one[:, 0, i, 0], traj[:, 0, i, zi], atol=1e-5, rtol=0)


def test_padding_agents_do_not_change_real_agents():
    inp = scene_input(5)
    net = GripNet(SMALL, members=1)
    pad_hist = np.concatenate([inp.hist, np.full((3, *inp.hist.shape[1:]), 7.0, np.float32)])
    pad_valid = np.concatenate([inp.valid, np.ones((3, inp.valid.shape[1]), bool)])
    pad_kind = np.concatenate([inp.kind, np.zeros(3, np.int64)])
    mask = np.arange(8) < 5
    a = build_batch(inp.hist[None], inp.valid[None], inp.kind[None])
    b = build_batch(pad_hist[None], pad_valid[None], pad_kind[None], mask[None])
    la, ta = net(a)
    lb, tb = net(b)
    torch.testing.assert_close(la, lb[:, :, :5], atol=1e-5, rtol=0)
    torch.testing.assert_close(ta, tb[:, :, :5], atol=1e-4, rtol=0)


def _check_equivariance(net: GripNet) -> None:
    pred = GripPredictor(net)
    inp = scene_input(9, seed=4)
    angle, shift = 2.3, np.array([-310.0, 145.0])
    p0, p1 = pred.predict(inp), pred.predict(transform_input(inp, angle, shift))
    c, s = np.cos(angle), np.sin(angle)
    expect = p0.traj @ np.array([[c, -s], [s, c]]).T + shift
    np.testing.assert_allclose(p1.traj, expect, atol=2e-3)
    np.testing.assert_allclose(p1.probs, p0.probs, atol=1e-4)
    assert not np.allclose(p0.traj[..., 0, :, :], p0.traj[..., 1, :, :])  # not degenerate


def test_rotating_and_translating_the_scene_moves_the_prediction_untrained():
    _check_equivariance(GripNet(SMALL, members=2, seeds=[5, 6]))


def test_rotating_and_translating_the_scene_moves_the_prediction_trained(trained):
    _check_equivariance(trained[0])


def test_default_size_fits_the_weight_budget():
    per_member = sum(int(np.prod(s)) for s in param_shapes(GripConfig()).values())
    assert 6 * per_member * 4 < 20e6  # ensemble of 5 plus EDL, float32 bytes
    assert count_flops(GripConfig(), 5, 50) > count_flops(GripConfig(), 5, 10)
