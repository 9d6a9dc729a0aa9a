import numpy as np

from predictors.base import FRAME_DT_S, TF, TH, PredictionInput
from predictors.baselines.kinematic import KinematicPredictor


def _straight(speed: float = 8.0, heading: float = 0.7) -> PredictionInput:
    t = (np.arange(TH) - (TH - 1)) * FRAME_DT_S
    d = np.array([np.cos(heading), np.sin(heading)])
    xy = np.array([12.0, -3.0]) + speed * t[:, None] * d
    hist = np.concatenate([xy, np.full((TH, 1), heading), np.full((TH, 1), speed)], -1)
    return PredictionInput(
        hist=hist[None].astype(np.float32),
        valid=np.ones((1, TH), bool),
        kind=np.array([0]),
        ids=np.array([7]),
    )


def test_straight_constant_speed_track_is_exact():
    inp = _straight()
    out = KinematicPredictor().predict(inp)
    out.validate()
    t = np.arange(1, TF + 1) * FRAME_DT_S
    d = np.array([np.cos(0.7), np.sin(0.7)])
    expect = np.array([12.0, -3.0]) + 8.0 * t[:, None] * d
    np.testing.assert_allclose(out.traj[0, 0, 0], expect, atol=1e-4)
    assert out.probs[0, 0].argmax() == 0  # no yaw rate, moving: straight is most likely


def test_turn_hypotheses_bend_the_right_way_and_stop_stops():
    out = KinematicPredictor().predict(_straight(speed=6.0, heading=0.0))
    left, right, stop = out.traj[0, 0, 1], out.traj[0, 0, 2], out.traj[0, 0, 3]
    assert left[-1, 1] > -3.0 + 1.0 and right[-1, 1] < -3.0 - 1.0
    assert np.allclose(stop[-2], stop[-1])  # car at 6 m/s, 3 m/s^2: stopped after 2 s
    np.testing.assert_allclose(stop[-1, 0] - 12.0, 6.0**2 / (2 * 3.0), atol=1e-4)


def test_nan_input_is_invalid_and_finite():
    inp = _straight()
    hist = inp.hist.copy()
    hist[0, -1, 3] = np.nan
    out = KinematicPredictor().predict(
        PredictionInput(hist=hist, valid=inp.valid, kind=inp.kind, ids=inp.ids)
    )
    assert not out.valid[0] and np.isfinite(out.traj).all() and np.isfinite(out.probs).all()


def test_inference_says_numpy_and_its_version():
    pred = KinematicPredictor()
    assert pred.inference == f"numpy/{np.__version__}"
    assert pred.predict(_straight()).traj.dtype == np.float32  # float64 maths, cast at the end
