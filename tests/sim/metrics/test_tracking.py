"""CLEAR MOT counts on hand-made cases and against py-motmetrics on random sequences."""

from __future__ import annotations

import math

import motmetrics as mm
import numpy as np

from sim.metrics.tracking import TrackingMetrics
from sim.types import Snapshot


def snap(ids, xy, ego: int = -1) -> Snapshot:
    n = len(ids)
    return Snapshot(
        t_s=0.0,
        ids=np.asarray(ids, np.int64),
        kind=np.zeros(n, np.int64),
        xy=np.asarray(xy, float).reshape(n, 2),
        heading=np.zeros(n),
        speed=np.zeros(n),
        accel=np.zeros(n),
        size=np.ones((n, 2)),
        ego=ego,
    )


def test_perfect_tracks_and_an_id_switch():
    m = TrackingMetrics(match_m=1.0)
    m.update(snap([1, 2], [[0, 0], [10, 0]]), snap([100, 101], [[0.1, 0], [10, 0.2]]))
    m.update(snap([1, 2], [[1, 0], [11, 0]]), snap([100, 101], [[1, 0], [11, 0]]))
    out = m.finish()
    assert out["mota"] == 1.0 and out["id_switches"] == 0
    assert math.isclose(out["track_rmse_m"], math.sqrt((0.01 + 0.04) / 4))
    # agent 2 is now followed by a new track: one switch, and 101 is a false positive far away
    m.update(snap([1, 2], [[2, 0], [12, 0]]), snap([100, 101, 102], [[2, 0], [30, 0], [12, 0]]))
    out = m.finish()
    assert out["id_switches"] == 1 and out["track_false_positives"] == 1
    assert math.isclose(out["mota"], 1 - 2 / 6)


def test_the_ego_is_left_out_and_misses_count():
    m = TrackingMetrics()
    m.update(
        snap([7, 1, 2], [[0, 0], [5, 0], [9, 9]], ego=0), snap([7, 100], [[0, 0], [5, 0]], ego=0)
    )
    out = m.finish()
    assert out["track_truth_count"] == 2 and out["track_misses"] == 1
    assert out["track_false_positives"] == 0 and math.isclose(out["mota"], 0.5)
    assert math.isnan(TrackingMetrics().finish()["mota"])


def test_agrees_with_motmetrics_on_random_sequences():
    rng = np.random.default_rng(0)
    for trial in range(5):
        ours = TrackingMetrics(match_m=2.0)
        acc = mm.MOTAccumulator(auto_id=True)
        pos = rng.uniform(0, 30, (6, 2))
        for _ in range(40):
            pos += rng.normal(0, 0.3, pos.shape)
            truth_ids = np.flatnonzero(rng.random(6) > 0.1) + 1
            # tracks: noisy copies with occasional drops, spurious tracks and relabels
            tr_rows = np.flatnonzero(rng.random(6) > 0.15)
            tr_ids = 100 + tr_rows + 10 * (rng.random(tr_rows.size) < 0.05)
            tr_xy = pos[tr_rows] + rng.normal(0, 0.8, (tr_rows.size, 2))
            if rng.random() < 0.2:
                tr_ids = np.append(tr_ids, 999)
                tr_xy = np.vstack([tr_xy, rng.uniform(0, 30, (1, 2))])
            t_xy = pos[truth_ids - 1]
            ours.update(snap(truth_ids, t_xy), snap(tr_ids, tr_xy))
            d = np.hypot(*(t_xy[:, None] - tr_xy[None]).transpose(2, 0, 1))
            acc.update(truth_ids.tolist(), tr_ids.tolist(), np.where(d <= 2.0, d**2, np.nan))
        summary = mm.metrics.create().compute(
            acc, metrics=["mota", "num_switches", "num_misses", "num_false_positives"]
        )
        out = ours.finish()
        assert out["id_switches"] == int(summary["num_switches"].iloc[0]), trial
        assert out["track_misses"] == int(summary["num_misses"].iloc[0]), trial
        assert out["track_false_positives"] == int(summary["num_false_positives"].iloc[0]), trial
        assert math.isclose(out["mota"], float(summary["mota"].iloc[0]), abs_tol=1e-12), trial
