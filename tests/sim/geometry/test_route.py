"""Route: projections (one point in Python floats = the vectorised path), box test, windows."""

from __future__ import annotations

import numpy as np

from sim.geometry.route import Route


def test_one_point_projection_equals_the_vectorised_one_bit_for_bit():
    rng = np.random.default_rng(11)
    for _ in range(200):
        pts = np.cumsum(rng.normal(scale=10.0, size=(int(rng.integers(1, 10)), 2)), axis=0)
        route = Route(pts)
        queries = np.concatenate([rng.normal(scale=30.0, size=(20, 2)) + pts.mean(0), pts])
        batch = route.project(queries)  # (M,) each: the vectorised path
        for i, q in enumerate(queries):
            one = route.project(q)
            for got, want in zip(one, batch, strict=True):
                assert got.shape == ()
                assert float(got) == float(want[i])


def test_projection_of_a_straight_route():
    route = Route(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]))
    s, d, h = route.project(np.array([5.0, 2.0]))
    assert (float(s), float(d), float(h)) == (5.0, 2.0, 0.0)
    s, d, _ = route.project(np.array([-3.0, -1.0]))  # before the start: extrapolated
    assert (float(s), float(d)) == (-3.0, -1.0)


def test_near_is_the_grown_bounding_box():
    route = Route(np.array([[0.0, 0.0], [10.0, 5.0]]))
    q = np.array([[[-1.0, 2.0], [11.5, 5.0], [5.0, 7.1]], [[3.0, -2.5], [0.0, 0.0], [9.0, 9.0]]])
    np.testing.assert_array_equal(route.near(q, 2.0), [[True, True, False], [False, True, False]])
    margins = np.array([[0.5], [3.0]])  # one per leading index
    np.testing.assert_array_equal(
        route.near(q, margins), [[False, False, False], [True, True, False]]
    )


def test_window_keeps_arc_lengths():
    route = Route(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [20.0, 10.0]]))
    win = route.window(5.0, 15.0)
    np.testing.assert_allclose(win.points, [[5.0, 0.0], [10.0, 0.0], [10.0, 5.0]])
    np.testing.assert_allclose(win.s, [5.0, 10.0, 15.0])
    assert float(win.project(np.array([10.0, 2.0]))[0]) == float(
        route.project(np.array([10.0, 2.0]))[0]
    )


def test_window_equals_the_straightforward_construction_bit_for_bit():
    """Window ends by floats and bisect = point_at of the ends and a mask of the inner points."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        pts = np.cumsum(rng.normal(scale=10.0, size=(int(rng.integers(2, 10)), 2)), axis=0)
        route = Route(pts)
        s_lo = float(rng.uniform(route.s[0] - 5.0, route.s[-1]))
        s_hi = s_lo + float(rng.choice([1e-4, rng.uniform(0.0, 60.0)]))
        if rng.random() < 0.2:  # an end exactly on a vertex
            s_lo = float(route.s[int(rng.integers(0, route.s.size))])
        win = route.window(s_lo, s_hi)
        lo, hi = max(s_lo, float(route.s[0])), min(s_hi, float(route.s[-1]))
        hi = lo + 1e-3 if hi - lo < 1e-3 else hi
        ends, _ = route.point_at(np.array([lo, hi]))
        inner = route.points[(route.s > lo) & (route.s < hi)]
        want = Route(np.vstack([ends[:1], inner, ends[1:]]), s_offset=lo)
        assert win.points.tobytes() == want.points.tobytes()
        assert win.s.tobytes() == want.s.tobytes()


def _reference_project(route: Route, q: np.ndarray) -> tuple[np.ndarray, ...]:
    """The projection written plainly on ``(M, S)`` arrays (points first)."""
    p0, u, length = route.points[:-1], route.seg_dir, route.seg_len
    rx, ry = q[:, 0:1] - p0[:, 0], q[:, 1:2] - p0[:, 1]
    along = rx * u[:, 0] + ry * u[:, 1]
    t = np.minimum(np.maximum(along, 0.0), length)
    fx, fy = q[:, 0:1] - (p0[:, 0] + t * u[:, 0]), q[:, 1:2] - (p0[:, 1] + t * u[:, 1])
    best = np.argmin(fx * fx + fy * fy, axis=1)
    rows = np.arange(q.shape[0])
    lo = np.where(best == 0, -np.inf, 0.0)
    hi = np.where(best == length.size - 1, np.inf, length[best])
    s = route.s[best] + np.minimum(np.maximum(along[rows, best], lo), hi)
    d = u[best, 0] * ry[rows, best] - u[best, 1] * rx[rows, best]
    return s, d, route.seg_heading[best]


def test_projection_equals_the_plain_definition_bit_for_bit():
    rng = np.random.default_rng(5)
    for _ in range(200):
        pts = np.cumsum(rng.normal(scale=10.0, size=(int(rng.integers(1, 12)), 2)), axis=0)
        if pts.shape[0] > 2 and rng.random() < 0.3:
            pts[1] = pts[0]  # a duplicate point, dropped
        route = Route(pts, s_offset=float(rng.uniform(-50.0, 50.0)))
        assert (
            route.s.tobytes()
            == (route.s[0] + np.concatenate([[0.0], np.cumsum(route.seg_len)])).tobytes()
        )
        q = rng.normal(scale=30.0, size=(int(rng.integers(1, 300)), 2)) + pts.mean(0)
        for got, want in zip(route.project(q), _reference_project(route, q), strict=True):
            assert got.tobytes() == want.tobytes()
        s, _, _ = route.project(q.reshape(-1, 1, 2))
        assert s.shape == (q.shape[0], 1)


def test_window_arrays_equal_the_general_construction_bit_for_bit():
    """Every array of a window equals ``Route(points, s_offset)`` of its points, also for
    ends on or next to a vertex, and a window asked for again is the one kept."""
    rng = np.random.default_rng(17)
    for _ in range(500):
        pts = np.cumsum(rng.normal(scale=10.0, size=(int(rng.integers(2, 10)), 2)), axis=0)
        route = Route(pts, s_offset=float(rng.uniform(-20.0, 20.0)))
        s_lo = float(rng.uniform(route.s[0] - 5.0, route.s[-1] + 1.0))
        s_hi = s_lo + float(rng.choice([0.0, 1e-4, rng.uniform(0.0, 80.0)]))
        if rng.random() < 0.3:  # an end on a vertex, or a hair beside one
            vertex = float(route.s[int(rng.integers(0, route.s.size))])
            s_lo = vertex + float(rng.choice([0.0, 1e-10, -1e-10]))
        if rng.random() < 0.3:
            s_hi = float(route.s[int(rng.integers(0, route.s.size))])
        win = route.window(s_lo, s_hi)
        want = Route(win.points, s_offset=float(win.s[0]))
        for name in ("points", "seg_len", "seg_dir", "seg_heading", "s", "lo", "hi"):
            assert getattr(win, name).tobytes() == getattr(want, name).tobytes(), name
        assert route.window(s_lo, s_hi) is win  # kept
        q = rng.normal(scale=20.0, size=(30, 2)) + pts.mean(0)
        for got, ref in zip(win.project(q), want.project(q), strict=True):
            assert got.tobytes() == ref.tobytes()
