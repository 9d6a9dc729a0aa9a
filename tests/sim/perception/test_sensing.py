"""Tests of the sensing model: noise statistics, dropout, latency, determinism, truth intact."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.spec import Sensing
from sim.perception.sensing import SensingModel
from sim.types import Snapshot


def make_truth(n: int = 400, t_s: float = 0.0, ego: int = 0) -> Snapshot:
    rng = np.random.default_rng(123)
    return Snapshot(
        t_s=t_s,
        ids=np.arange(100, 100 + n, dtype=np.int64),
        kind=rng.integers(0, 6, n),
        xy=rng.uniform(-50, 50, (n, 2)),
        heading=rng.uniform(-np.pi, np.pi, n),
        speed=rng.uniform(0, 15, n),
        accel=np.zeros(n),
        size=np.ones((n, 2)),
        ego=ego,
        route_maneuver=rng.integers(-1, 4, n),
    )


def test_noise_statistics_and_ego_exact() -> None:
    truth = make_truth()
    model = SensingModel(Sensing(pos_noise_std_m=0.8, heading_noise_std_rad=0.1), 0.1, seed=1)
    dx, dh = [], []
    for _ in range(50):
        seen = model.observe(truth)
        assert np.array_equal(seen.xy[0], truth.xy[0])  # the ego is not noised
        assert seen.heading[0] == truth.heading[0]
        dx.append(seen.xy[1:] - truth.xy[1:])
        d = (seen.heading[1:] - truth.heading[1:] + np.pi) % (2 * np.pi) - np.pi
        dh.append(d)
    dx, dh = np.concatenate(dx), np.concatenate(dh)
    assert abs(dx.mean()) < 0.02
    assert dx.std() == pytest.approx(0.8, rel=0.03)
    assert dh.std() == pytest.approx(0.1, rel=0.03)
    assert np.all(np.abs(seen.heading) <= np.pi)
    np.testing.assert_array_equal(seen.speed, truth.speed)


def test_dropout_rate_never_drops_ego() -> None:
    truth = make_truth(ego=7)
    model = SensingModel(Sensing(dropout_prob=0.25), 0.1, seed=2)
    kept = []
    for _ in range(50):
        seen = model.observe(truth)
        assert seen.ego >= 0 and seen.ids[seen.ego] == truth.ids[7]
        seen.validate()
        rows = np.searchsorted(truth.ids, seen.ids)
        np.testing.assert_array_equal(seen.route_maneuver, truth.route_maneuver[rows])
        np.testing.assert_array_equal(seen.xy, truth.xy[rows])
        kept.append((seen.num_agents - 1) / (truth.num_agents - 1))
    assert np.mean(kept) == pytest.approx(0.75, abs=0.01)


def test_latency_returns_old_snapshot_with_its_time() -> None:
    model = SensingModel(Sensing(latency_steps=3), 0.1, seed=0)
    times = []
    for k in range(8):
        times.append(model.observe(make_truth(n=5, t_s=0.1 * k)).t_s)
    # oldest available until the buffer holds 3 steps, then exactly 3 steps behind
    np.testing.assert_allclose(times, [0.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3, 0.4])


def test_seeded_determinism_and_reset() -> None:
    spec = Sensing(pos_noise_std_m=1.0, heading_noise_std_rad=0.2, dropout_prob=0.3)
    truth = make_truth(n=30)
    a = SensingModel(spec, 0.1, seed=5)
    b = SensingModel(spec, 0.1, seed=5)
    c = SensingModel(spec, 0.1, seed=6)
    sa, sb, sc = (m.observe(truth) for m in (a, b, c))
    np.testing.assert_array_equal(sa.ids, sb.ids)
    np.testing.assert_array_equal(sa.xy, sb.xy)
    assert not np.array_equal(
        sa.xy[: min(sa.num_agents, sc.num_agents)], sc.xy[: min(sa.num_agents, sc.num_agents)]
    )
    a.reset(5)
    np.testing.assert_array_equal(a.observe(truth).xy, sa.xy)


def test_truth_untouched() -> None:
    truth = make_truth(n=20)
    names = ("ids", "xy", "heading", "speed", "route_maneuver")
    before = {k: getattr(truth, k).copy() for k in names}
    model = SensingModel(
        Sensing(pos_noise_std_m=1.0, heading_noise_std_rad=0.3, dropout_prob=0.5), 0.1, seed=0
    )
    seen = model.observe(truth)
    seen.xy[:] = 0.0  # writing to the observation must not reach the truth
    for k, v in before.items():
        np.testing.assert_array_equal(getattr(truth, k), v)


def test_perfect_sensing_is_identity() -> None:
    truth = make_truth(n=10)
    model = SensingModel(Sensing(), 0.1, seed=0)
    assert model.is_perfect
    seen = model.observe(truth)
    np.testing.assert_array_equal(seen.xy, truth.xy)
    np.testing.assert_array_equal(seen.heading, truth.heading)
    assert seen.ego == truth.ego


def test_docstring_example() -> None:
    import doctest

    import sim.perception.sensing

    assert doctest.testmod(sim.perception.sensing).failed == 0
