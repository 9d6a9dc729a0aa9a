import numpy as np

from predictors.baselines.kinematic import KinematicPredictor
from predictors.grip.predictor import GripPredictor
from predictors.inference import predict_windows


class _PerScene:
    """A predictor without ``predict_scenes`` (exercises the fallback path)."""

    def __init__(self, inner):
        self.inner = inner
        self.name = "per_scene"

    def predict(self, inp):
        return self.inner.predict(inp)


def test_batched_windows_equal_per_scene_predictions(windows, trained):
    pred = GripPredictor(trained[0])
    fast, index = predict_windows(pred, windows, batch_scenes=7)
    slow, index2 = predict_windows(_PerScene(pred), windows)
    np.testing.assert_array_equal(index, index2)
    assert fast.probs.shape == (3, windows.num_samples, 4)
    np.testing.assert_allclose(fast.traj, slow.traj, atol=1e-4)
    np.testing.assert_allclose(fast.probs, slow.probs, atol=1e-5)
    np.testing.assert_array_equal(fast.ids, windows.ids[index[:, 0], index[:, 1]])


def test_kinematic_baseline_batched(windows):
    pred, index = predict_windows(KinematicPredictor(), windows, batch_scenes=5)
    assert pred.num_members == 1 and pred.num_agents == len(index) == windows.num_samples
    assert pred.valid.all()


def test_sampled_trajectories_are_kept_per_target_sample():
    """A sampling predictor's draws follow its target samples (the sample-based scores,
    APE_samples / FPE_samples, are then calibrated and evaluated offline like the others)."""
    from predictors.base import Prediction
    from predictors.data.synthetic import make_windows
    from predictors.inference import predict_windows

    class Sampler:
        name = "sampler"

        def predict(self, inp):
            n = inp.hist.shape[0]
            base = np.broadcast_to(inp.hist[None, :, -1:, None, :2], (2, n, 3, 6, 2))
            samples = base + np.arange(n, dtype=np.float32)[None, :, None, None, None]
            return Prediction(
                probs=np.full((2, n, 3), 1 / 3, np.float32),
                traj=np.ascontiguousarray(base[:, :, :3]).astype(np.float32),
                valid=np.ones(n, bool),
                ids=np.asarray(inp.ids),
                mode_names=None,
                samples=np.ascontiguousarray(samples).astype(np.float32),
            )

    windows = make_windows(episodes=2, scenes_per_episode=3, seed=1)
    pred, index = predict_windows(Sampler(), windows, batch_scenes=2)
    assert pred.samples is not None and pred.samples.shape == (2, len(index), 3, 6, 2)
    for j, (scene, slot) in enumerate(index):
        real = np.flatnonzero(windows.agent_mask[scene])
        row = int(np.flatnonzero(real == slot)[0])  # the agent's row in its scene's input
        now = windows.hist[scene, slot, -1, :2]
        np.testing.assert_allclose(pred.samples[0, j, 0, 0], now + row, rtol=1e-6)
