import numpy as np
import torch

from predictors.grip.features import build_batch, sanitize, to_local, to_world
from tests.fakes.predictors import scene_input, transform_input


def test_features_are_invariant_to_rotation_and_translation():
    inp = scene_input(7)
    moved = transform_input(inp, 1.1, np.array([250.0, -80.0]))
    a = build_batch(inp.hist[None], inp.valid[None], inp.kind[None])
    b = build_batch(moved.hist[None], moved.valid[None], moved.kind[None])
    torch.testing.assert_close(a.node, b.node, atol=2e-5, rtol=0)
    torch.testing.assert_close(a.edge, b.edge, atol=2e-5, rtol=0)
    torch.testing.assert_close(a.dist_m, b.dist_m, atol=2e-4, rtol=0)


def test_distances_are_torch_float32_square_roots_of_the_scaled_offsets():
    """The graph is thresholded on these distances, so their rounding is part of the model:
    torch's vectorised sqrt (the one training used), which differs from numpy's in the last
    bit for a good share of inputs."""
    from predictors.grip.features import POS_SCALE_M

    inp = scene_input(9)
    b = build_batch(inp.hist[None], inp.valid[None], inp.kind[None])
    xy = b.xv[..., :2]  # (B, TH, N, 2) scaled world positions
    d = xy[:, :, None, :, :] - xy[:, :, :, None, :]  # (B, TH, i, j, 2) = x_j - x_i
    want = torch.sqrt(d[..., 0].square() + d[..., 1].square()) * POS_SCALE_M
    assert torch.equal(b.dist_m, want)


def test_invalid_frames_are_zero_and_excluded_from_pairs():
    inp = scene_input(5)
    valid = inp.valid.copy()
    valid[2, :3] = False
    b = build_batch(inp.hist[None], valid[None], inp.kind[None])
    assert torch.all(b.node[0, :3, 2] == 0)
    assert not b.pair_valid[0, :3, 2].any() and not b.pair_valid[0, :3, :, 2].any()
    assert not b.pair_valid[0, :, range(5), range(5)].any()  # no self pairs


def test_sanitize_drops_non_finite_agents_only():
    inp = scene_input(4)
    hist = inp.hist.copy()
    hist[1, 3, 0] = np.nan
    hist[2, 0, 1] = np.inf
    valid = inp.valid.copy()
    valid[2, 0] = False  # an unobserved frame may hold anything
    clean, v, ok = sanitize(hist, valid)
    assert ok.tolist() == [True, False, True, True]
    assert np.isfinite(clean).all() and not v[1].any()


def test_to_world_inverts_to_local():
    rng = np.random.default_rng(0)
    xy = torch.from_numpy(rng.normal(size=(2, 3, 6, 2)).astype(np.float32)) * 20
    origin = torch.from_numpy(rng.normal(size=(2, 3, 2)).astype(np.float32))
    heading = torch.from_numpy(rng.uniform(-3, 3, size=(2, 3)).astype(np.float32))
    back = to_world(to_local(xy, origin, heading)[None], origin, heading)[0]
    torch.testing.assert_close(back, xy, atol=1e-4, rtol=0)
