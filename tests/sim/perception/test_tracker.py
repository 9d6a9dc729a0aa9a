"""The tracker on known cases: convergence, crossing targets, dropout, occlusion, birth and
death, and its Kalman filter against filterpy's on the same measurements."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from predictors.base import KINDS
from sim.perception.tracker import TRACK_ID_BASE, Tracker, TrackerConfig
from sim.types import Snapshot

DT = 0.1
CAR, PED = KINDS.index("car"), KINDS.index("pedestrian")


def detections(t: float, ids, xy, heading, speed, kind=None, ego: int = -1) -> Snapshot:
    n = len(ids)
    return Snapshot(
        t_s=t,
        ids=np.asarray(ids, np.int64),
        kind=np.asarray(kind if kind is not None else [CAR] * n, np.int64),
        xy=np.asarray(xy, float).reshape(n, 2),
        heading=np.asarray(heading, float),
        speed=np.asarray(speed, float),
        accel=np.zeros(n),
        size=np.tile([4.5, 1.8], (n, 1)),
        ego=ego,
    )


def straight_runs(steps: int, starts, velocities, noise: float = 0.0, seed: int = 0):
    """Detections of agents 1..A moving at constant velocity, with position noise."""
    rng = np.random.default_rng(seed)
    starts, velocities = np.asarray(starts, float), np.asarray(velocities, float)
    for k in range(steps):
        t = k * DT
        xy = starts + velocities * t + rng.normal(0.0, noise, starts.shape)
        heading = np.arctan2(velocities[:, 1], velocities[:, 0])
        speed = np.hypot(velocities[:, 0], velocities[:, 1])
        yield detections(t, np.arange(1, len(starts) + 1), xy, heading, speed)


def test_one_target_converges_with_one_stable_id():
    tracker = Tracker(DT, TrackerConfig(pos_std_m=0.3))
    errors, ids = [], set()
    for k, det in enumerate(straight_runs(60, [[0.0, 0.0]], [[10.0, 0.0]], noise=0.3, seed=1)):
        out = tracker.update(det)
        if k >= 1:
            assert out.snapshot.num_agents == 1
            ids.add(int(out.snapshot.ids[0]))
            truth = np.array([10.0 * k * DT, 0.0])
            errors.append(np.hypot(*(out.snapshot.xy[0] - truth)))
    assert ids == {TRACK_ID_BASE}
    late = np.array(errors[20:])
    assert np.sqrt((late**2).mean()) < 0.3  # smoother than the 0.3 m detections
    assert abs(out.snapshot.speed[0] - 10.0) < 0.5
    assert abs(out.snapshot.heading[0]) < 0.05
    assert int(out.truth_ids[0]) == 1


def test_birth_needs_two_hits_and_a_tentative_track_dies_on_its_first_miss():
    tracker = Tracker(DT)
    first = tracker.update(detections(0.0, [5], [[0, 0]], [0.0], [5.0]))
    assert first.snapshot.num_agents == 0  # tentative
    lost = tracker.update(detections(0.1, [], [], [], []))
    assert lost.snapshot.num_agents == 0 and tracker.num_tracks == 0
    tracker.update(detections(0.2, [5], [[1, 0]], [0.0], [5.0]))
    second = tracker.update(detections(0.3, [5], [[1.5, 0]], [0.0], [5.0]))
    assert second.snapshot.num_agents == 1


def test_crossing_targets_keep_their_ids():
    # two cars crossing at right angles through the same point at the same time
    starts = [[-20.0, 0.0], [0.0, -20.0]]
    vels = [[10.0, 0.0], [0.0, 10.0]]
    tracker = Tracker(DT, TrackerConfig(pos_std_m=0.2))
    pairs = set()
    for det in straight_runs(40, starts, vels, noise=0.2, seed=3):
        out = tracker.update(det)
        pairs |= {(int(a), int(b)) for a, b in zip(out.snapshot.ids, out.truth_ids, strict=True)}
    # each track only ever followed one car
    assert pairs == {(TRACK_ID_BASE, 1), (TRACK_ID_BASE + 1, 2)}


def test_id_persists_through_a_short_occlusion_and_coasts_meanwhile():
    tracker = Tracker(DT, TrackerConfig(coast_s=0.5, max_misses_s=1.5))
    runs = list(straight_runs(40, [[0.0, 0.0]], [[8.0, 0.0]]))
    seen_coasting = False
    for k, det in enumerate(runs):
        hidden = 10 <= k < 18  # 0.8 s without detections
        out = tracker.update(detections(det.t_s, [], [], [], []) if hidden else det)
        if hidden and out.snapshot.num_agents:
            assert out.coasting[0]
            assert abs(out.snapshot.xy[0, 0] - 8.0 * det.t_s) < 0.3  # predicted on
            seen_coasting = True
        if hidden and k >= 10 + 6:
            assert out.snapshot.num_agents == 0  # past coast_s: not reported, still held
    assert seen_coasting
    assert set(out.snapshot.ids.tolist()) == {TRACK_ID_BASE}


def test_a_long_absence_ends_the_track_and_a_new_one_gets_a_new_id():
    tracker = Tracker(DT, TrackerConfig(max_misses_s=0.5))
    runs = list(straight_runs(40, [[0.0, 0.0]], [[8.0, 0.0]]))
    for k, det in enumerate(runs):
        out = tracker.update(detections(det.t_s, [], [], [], []) if 10 <= k < 20 else det)
    assert set(out.snapshot.ids.tolist()) == {TRACK_ID_BASE + 1}


def test_random_dropout_keeps_ids():
    rng = np.random.default_rng(4)
    tracker = Tracker(DT, TrackerConfig(pos_std_m=0.3))
    starts = [[0.0, 0.0], [0.0, 3.5], [30.0, -10.0]]
    vels = [[10.0, 0.0], [9.0, 0.0], [0.0, 1.4]]
    ids_of = {}
    for det in straight_runs(80, starts, vels, noise=0.3, seed=5):
        keep = rng.random(det.num_agents) >= 0.15
        rows = np.flatnonzero(keep)
        seen = detections(det.t_s, det.ids[rows], det.xy[rows], det.heading[rows], det.speed[rows])
        out = tracker.update(seen)
        for tid, truth in zip(out.snapshot.ids, out.truth_ids, strict=True):
            ids_of.setdefault(int(truth), set()).add(int(tid))
    assert all(len(v) == 1 for v in ids_of.values()) and len(ids_of) == 3


def test_kinds_never_mix_and_the_ego_passes_through():
    tracker = Tracker(DT)
    for k in range(5):
        det = detections(
            k * DT,
            [99, 1, 2],
            [[-10.0 + k, 0.0], [0.0, 0.0], [0.05, 0.0]],
            [0.0, 0.0, 0.0],
            [10.0, 0.0, 0.0],
            kind=[CAR, CAR, PED],
            ego=0,
        )
        out = tracker.update(det)
    snap = out.snapshot
    assert snap.ego == 0 and snap.ids[0] == 99 and np.allclose(snap.xy[0], [-6.0, 0.0])
    by_truth = dict(zip(out.truth_ids[1:].tolist(), snap.kind[1:].tolist(), strict=True))
    assert by_truth == {1: CAR, 2: PED}


def test_kalman_step_equals_filterpy():
    cfg = TrackerConfig(pos_std_m=0.4, accel_std_mps2=2.0)
    tracker = Tracker(DT, cfg)
    kf = KalmanFilter(dim_x=4, dim_z=4)
    kf.F = tracker._F.copy()
    kf.H = np.eye(4)
    kf.Q = cfg.accel_std_mps2**2 * tracker._Q_unit
    runs = list(straight_runs(30, [[0.0, 0.0]], [[6.0, 2.0]], noise=0.4, seed=8))
    for k, det in enumerate(runs):
        tracker.update(det)
        z, r = tracker._measurements(det, np.array([0]))
        if k == 0:
            kf.x = z[0].copy()
            kf.P = np.diag(r[0])
            continue
        kf.R = np.diag(r[0])
        kf.predict()
        kf.update(z[0])
        np.testing.assert_allclose(tracker._x[0], kf.x, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(tracker._P[0], kf.P, rtol=1e-9, atol=1e-12)


def test_for_sensing_matches_the_sensor_and_bad_configs_are_refused():
    from scenarios.spec import Sensing

    cfg = TrackerConfig.for_sensing(Sensing(pos_noise_std_m=0.8, heading_noise_std_rad=0.1))
    assert cfg.pos_std_m == 0.8 and cfg.heading_std_rad == 0.1
    assert TrackerConfig.for_sensing(Sensing()).pos_std_m == TrackerConfig().pos_std_m
    with pytest.raises(ValueError):
        TrackerConfig(gate_prob=1.0)
    with pytest.raises(ValueError):
        Tracker(0.0)
