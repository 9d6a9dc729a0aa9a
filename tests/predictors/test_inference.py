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
