"""Tests of the history buffer: 2 Hz sampling, validity masks, features, subsets."""

from __future__ import annotations

import numpy as np
import pytest

from predictors.base import TH
from sim.perception.history import HistoryBuffer
from sim.types import Snapshot


def snap(t_s: float, ids: list[int], ego: int = -1) -> Snapshot:
    ids_a = np.array(ids, dtype=np.int64)
    n = len(ids)
    # x encodes the time, y the id: easy to check which frame a value came from
    xy = np.stack([np.full(n, t_s), ids_a.astype(float)], axis=1)
    return Snapshot(
        t_s=t_s,
        ids=ids_a,
        kind=ids_a % 6,
        xy=xy,
        heading=np.full(n, 0.1 * t_s),
        speed=ids_a * 1.0,
        accel=np.zeros(n),
        size=np.ones((n, 2)),
        ego=ego,
    )


def test_two_hz_sampling_and_features() -> None:
    buf = HistoryBuffer(dt_s=0.1)
    for k in range(61):
        buf.push(snap(round(0.1 * k, 10), [3, 1, 2]))
    inp = buf.window(buf.latest)
    inp.validate()
    assert inp.valid.all()
    np.testing.assert_array_equal(inp.ids, [3, 1, 2])
    np.testing.assert_allclose(inp.hist[0, :, 0], [3.5, 4.0, 4.5, 5.0, 5.5, 6.0], atol=1e-5)
    np.testing.assert_allclose(inp.hist[:, 0, 1], [3, 1, 2])  # y is the agent's own
    np.testing.assert_allclose(inp.hist[0, :, 2], 0.1 * inp.hist[0, :, 0], atol=1e-5)
    np.testing.assert_allclose(inp.hist[:, -1, 3], [3, 1, 2])
    assert inp.t_s == pytest.approx(6.0)
    assert len(buf) <= (TH - 1) * 5 + 1  # old frames are dropped


def test_validity_for_late_appearing_and_gappy_agents() -> None:
    buf = HistoryBuffer(dt_s=0.1)
    for k in range(31):
        t = round(0.1 * k, 10)
        ids = [1] + ([2] if t >= 2.0 else []) + ([3] if abs(t - 1.5) > 1e-9 else [])
        buf.push(snap(t, ids))
    inp = buf.window(buf.latest)
    rows = {int(i): r for r, i in enumerate(inp.ids)}
    # frames at 0.5, 1.0, 1.5, 2.0, 2.5, 3.0 s
    assert inp.valid[rows[1]].tolist() == [True] * 6
    assert inp.valid[rows[2]].tolist() == [False, False, False, True, True, True]
    assert inp.valid[rows[3]].tolist() == [True, True, False, True, True, True]
    assert np.all(inp.hist[rows[2], :3] == 0.0)
    assert np.all(inp.hist[rows[3], 2] == 0.0)


def test_subset_and_max_agents_closest() -> None:
    buf = HistoryBuffer(dt_s=0.5)
    for k in range(6):
        buf.push(snap(0.5 * k, [10, 20, 30, 40], ego=0))
    now = buf.latest
    sub = buf.window(now, agent_ids=np.array([40, 20, 99]))
    np.testing.assert_array_equal(sub.ids, [20, 40])  # order of `now`, absent ids dropped
    near = buf.window(now, max_agents=2)  # centre = ego (id 10, y = 10)
    np.testing.assert_array_equal(near.ids, [10, 20])
    far = buf.window(now, max_agents=1, center_xy=np.array([2.5, 41.0]))
    np.testing.assert_array_equal(far.ids, [40])


def test_missing_frame_stays_invalid_not_shifted() -> None:
    buf = HistoryBuffer(dt_s=0.5)
    for t in (0.0, 0.5, 1.5, 2.0, 2.5):  # 1.0 s never pushed
        buf.push(snap(t, [1]))
    inp = buf.window(buf.latest)
    assert inp.valid[0].tolist() == [True, True, False, True, True, True]


def test_rejects_step_that_does_not_divide_frame() -> None:
    with pytest.raises(ValueError):
        HistoryBuffer(dt_s=0.3)


def test_docstring_example() -> None:
    import doctest

    import sim.perception.history

    assert doctest.testmod(sim.perception.history).failed == 0
