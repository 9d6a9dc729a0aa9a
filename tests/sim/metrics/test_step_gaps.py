"""The episode's per-step minimum gaps in one pass (``step_min_gaps``) against the definition
(every other agent's footprint gap to the ego's, step by step), and the encounters with the
ego's arc lengths given against those projecting them."""

from __future__ import annotations

import numpy as np

from sim.geometry.route import Route
from sim.metrics.episode import EpisodeMetrics, corners, footprint_gap, step_min_gaps
from sim.metrics.ssm import Track, encounter
from sim.types import Snapshot
from tests.fakes.sim import straight_map


def _snapshots(seed: int, steps: int) -> list[Snapshot]:
    """Crowded steps: overlapping and touching boxes, equal gaps, a NaN position, steps
    without an ego or with the ego alone."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(steps):
        n = int(rng.integers(1, 14))
        xy = rng.normal(scale=rng.choice([2.0, 8.0, 40.0]), size=(n, 2))
        if k % 5 == 0 and n > 2:
            xy[2] = xy[1] + [20.0, 0.0]  # a tie with row 1 when both face the same way
        if k % 11 == 3:
            xy[-1, 0] = np.nan
        heading = rng.uniform(-np.pi, np.pi, n)
        size = np.column_stack([rng.uniform(0.5, 12.0, n), rng.uniform(0.5, 2.6, n)])
        ego = -1 if k % 9 == 4 else int(rng.integers(0, n))
        out.append(
            Snapshot(
                t_s=0.1 * k,
                ids=rng.permutation(100)[:n].astype(np.int64),
                kind=np.zeros(n, np.int64),
                xy=xy,
                heading=heading,
                speed=np.zeros(n),
                accel=np.zeros(n),
                size=size,
                ego=ego,
            )
        )
    return out


def _per_step(steps) -> tuple[list[float], list[float]]:
    """The definition: each step's every other agent against the ego."""
    times, gaps = [], []
    for st in steps:
        if st.ego_row < 0 or st.ids.size < 2:
            continue
        e = st.ego_row
        others = np.arange(st.ids.size) != e
        ego_box = corners(st.xy[e : e + 1], st.heading[e : e + 1], st.size[e : e + 1])
        boxes = corners(st.xy[others], st.heading[others], st.size[others])
        times.append(st.t)
        gaps.append(float(footprint_gap(np.repeat(ego_box, boxes.shape[0], 0), boxes).min()))
    return times, gaps


def test_step_min_gaps_is_the_per_step_minimum_bit_for_bit():
    for seed in range(4):
        metrics = EpisodeMetrics(straight_map(), 0.1)
        for snap in _snapshots(seed, 300):
            metrics.update(snap)
        want_t, want = _per_step(metrics.steps)
        got_t, got = step_min_gaps(metrics.steps)
        assert got_t == want_t
        assert np.array_equal(np.array(got), np.array(want), equal_nan=True)
        assert np.isnan(got).any() and (np.array(got) == 0.0).any()  # the cases were there
    assert step_min_gaps([]) == ([], [])


def test_encounter_with_the_ego_arc_lengths_given():
    route = Route(straight_map().ego_route)
    t = np.arange(0.0, 8.0, 0.1)
    n = t.size
    ego = Track(
        0, 0, t, np.column_stack([20.0 + 10.0 * t, np.zeros(n)]), np.zeros(n),
        np.full(n, 10.0), np.zeros(n), 4.5, 1.8,
    )  # fmt: skip
    foes = [
        Track(  # crossing from the right on a collision course, for part of the ego's time
            1, 0, t[5:70], np.column_stack([np.full(65, 70.0), -40.0 + 8.0 * t[5:70]]),
            np.full(65, np.pi / 2), np.full(65, 8.0), np.zeros(65), 4.5, 1.8,
        ),
        Track(  # a slower leader on the ego's path
            2, 0, t, np.column_stack([45.0 + 5.0 * t, np.full(n, 0.3)]), np.zeros(n),
            np.full(n, 5.0), np.zeros(n), 4.5, 1.8,
        ),
    ]  # fmt: skip
    s = route.project(ego.xy)[0]
    for foe in foes:
        a = encounter(ego, route, foe)
        b = encounter(ego, route, foe, ego_s=s)
        assert np.array_equal(a.ttc, b.ttc, equal_nan=True) and a.pets == b.pets
        assert np.isfinite(a.ttc).any()  # a conflict to compute
