"""A polyline path with arc length: project points onto it, and walk along it.

Used by the planner (ego progress along ``RoadMap.ego_route``), the gate (which agents come
near the ego route) and the surrogate safety measures (distances to conflict points).
Everything is vectorised numpy; metres and radians.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from sim.types import RoadMap

JUNCTION_RADIUS_M = 20.0
"""Extent of the junction around ``RoadMap.junction_center`` (metres) where the road map has
no conflict zones to bound it: the one definition the planners and the metrics read."""


class Route:
    """A polyline ``(P, 2)`` with cumulative arc length ``s`` (metres).

    Consecutive duplicate points are dropped; a single point is a degenerate route of
    length 0 (projections then measure the distance to that point).
    """

    def __init__(self, points: np.ndarray, s_offset: float = 0.0) -> None:
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if pts.shape[0] == 0:
            raise ValueError("a route needs at least one point")
        seg = pts[1:] - pts[:-1]  # (P-1, 2)
        # drop consecutive duplicates (per component: no reduction over a length-2 axis)
        moves = np.abs(seg) > 1e-9  # (P-1, 2)
        kept = moves[:, 0] | moves[:, 1]
        if not kept.all():
            pts = pts[np.concatenate(([True], kept))]
            seg = pts[1:] - pts[:-1]
        if pts.shape[0] == 1:
            pts = np.vstack([pts, pts + [1e-6, 0.0]])
            seg = pts[1:] - pts[:-1]
        self.points = pts  # (P, 2)
        self.seg_len = np.hypot(seg[:, 0], seg[:, 1])  # (P-1,)
        self.seg_dir = seg / self.seg_len[:, None]  # (P-1, 2) unit tangents
        self.seg_heading = np.arctan2(seg[:, 1], seg[:, 0])  # (P-1,)
        s = np.empty(pts.shape[0])  # s_offset + [0, cumsum(seg_len)]
        s[0] = 0.0
        self.seg_len.cumsum(out=s[1:])
        s += s_offset
        self.s = s  # (P,)
        self.lo, self.hi = pts.min(axis=0), pts.max(axis=0)  # bounding box
        self._segments: list[tuple[float, float, float, float, float]] | None = None
        self._s_floats: list[float] | None = None  # ``s`` as Python floats (lazily)
        self._clamps: tuple[np.ndarray, np.ndarray] | None = None  # see _along_clamps
        self._windows: dict[tuple[float, float], Route] = {}  # the last few windows

    def window(self, s_lo: float, s_hi: float) -> Route:
        """The stretch ``[s_lo, s_hi]`` as a route with the same arc lengths (cheaper to
        project onto; beyond its ends it continues straight). The last few are kept: a
        standing ego asks for the same ones every step."""
        s_lo, s_hi = max(s_lo, float(self.s[0])), min(s_hi, float(self.s[-1]))
        if s_hi - s_lo < 1e-3:
            s_hi = s_lo + 1e-3
        win = self._windows.get((s_lo, s_hi))
        if win is None:
            if len(self._windows) >= 4:
                self._windows.clear()
            win = self._windows[(s_lo, s_hi)] = self._make_window(s_lo, s_hi)
        return win

    def _make_window(self, s_lo: float, s_hi: float) -> Route:
        # ``s`` increases: the points strictly inside (s_lo, s_hi) are one contiguous run
        s_list = self._s_list()
        first, stop = bisect.bisect_right(s_list, s_lo), bisect.bisect_left(s_list, s_hi)
        inner = self.points[first : max(first, stop)]
        pts = np.empty((inner.shape[0] + 2, 2))
        pts[0] = self._point_at_float(s_lo)
        pts[1:-1] = inner
        pts[-1] = self._point_at_float(s_hi)
        return Route(pts, s_offset=s_lo)

    def _s_list(self) -> list[float]:
        if self._s_floats is None:
            self._s_floats = self.s.tolist()
        return self._s_floats

    def _point_at_float(self, s: float) -> tuple[float, float]:
        """:meth:`point_at` of one arc length, in Python floats (the same IEEE operations:
        ``bisect_right`` is ``searchsorted(side="right")``)."""
        seg = min(max(bisect.bisect_right(self._s_list(), s) - 1, 0), self.seg_len.size - 1)
        px, py, ux, uy, _ = self._segment_floats()[seg]
        off = s - self._s_list()[seg]
        return px + off * ux, py + off * uy

    def near(self, xy: np.ndarray, margin_m: float) -> np.ndarray:
        """``(...)`` bool: points inside the route's bounding box grown by ``margin_m``."""
        q = np.asarray(xy)
        m = np.asarray(margin_m)  # scalar, or one margin per leading index
        x, y = q[..., 0], q[..., 1]  # per component: no reduction over a length-2 axis
        inside = (x >= self.lo[0] - m) & (x <= self.hi[0] + m)
        inside &= y >= self.lo[1] - m
        inside &= y <= self.hi[1] + m
        return inside

    @property
    def length_m(self) -> float:
        return float(self.s[-1] - self.s[0])

    def project(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Project points onto the route (nearest point on the polyline).

        Args:
            xy: ``(..., 2)`` metres.

        Returns:
            ``s (...)`` arc length of the foot point (extrapolated linearly before the start
            and after the end), ``d (...)`` signed lateral offset (left of the route is
            positive) and ``heading (...)`` of the route at the foot point.
        """
        q = np.asarray(xy, dtype=np.float64)
        shape = q.shape[:-1]
        if not shape:  # one point (the ego, every step): the same operations on floats
            s, d, heading = self._project_point(float(q[0]), float(q[1]))
            return np.asarray(s), np.asarray(d), np.asarray(heading)
        q = q.reshape(-1, 2)  # (M, 2)
        n_pts = q.shape[0]
        qx, qy = q[:, 0], q[:, 1]
        # (S, M) temporaries, segments first: numpy broadcasts a (S, 1) column over M points
        # much faster than a (S,) row over (M, S); per component, and in place where the
        # operands allow (this is the planner's and the gate's hot path)
        p0x, p0y = self.points[:-1, 0:1], self.points[:-1, 1:2]  # (S, 1)
        ux, uy = self.seg_dir[:, 0:1], self.seg_dir[:, 1:2]
        rx = qx - p0x  # (S, M)
        ry = qy - p0y
        along = rx * ux
        along += ry * uy
        t = np.maximum(along, 0.0)
        np.minimum(t, self.seg_len[:, None], out=t)
        fx = t * ux  # the foot point's offset: q - (p + t u), rounded as written
        fx += p0x
        np.subtract(qx, fx, out=fx)
        fy = t * uy
        fy += p0y
        np.subtract(qy, fy, out=fy)
        fx *= fx
        fy *= fy
        fx += fy
        best = fx.argmin(axis=0)  # (M,) the first nearest segment
        flat = best * n_pts + np.arange(n_pts)  # into the flattened (S, M) arrays
        # clamp to the foot segment, but extrapolate past the ends (before the start: s < 0)
        lo, hi = self._along_clamps()
        a = np.minimum(np.maximum(along.ravel()[flat], lo[best]), hi[best])
        s = self.s[best] + a
        d = self.seg_dir[best, 0] * ry.ravel()[flat] - self.seg_dir[best, 1] * rx.ravel()[flat]
        return s.reshape(shape), d.reshape(shape), self.seg_heading[best].reshape(shape)

    def _along_clamps(self) -> tuple[np.ndarray, np.ndarray]:
        """``(S,)`` lower and upper bounds of the along-segment offset per foot segment:
        ``[0, length]``, open towards the outside at the route's first and last segment."""
        if self._clamps is None:
            lo = np.zeros(self.seg_len.size)
            hi = self.seg_len.copy()
            lo[0], hi[-1] = -np.inf, np.inf
            self._clamps = lo, hi
        return self._clamps

    def _segment_floats(self) -> list[tuple[float, float, float, float, float]]:
        """Per segment ``(start x, start y, unit x, unit y, length)`` as Python floats."""
        if self._segments is None:
            self._segments = list(
                zip(
                    self.points[:-1, 0].tolist(),
                    self.points[:-1, 1].tolist(),
                    self.seg_dir[:, 0].tolist(),
                    self.seg_dir[:, 1].tolist(),
                    self.seg_len.tolist(),
                    strict=True,
                )
            )
        return self._segments

    def _project_point(self, x: float, y: float) -> tuple[float, float, float]:
        """:meth:`project` of one point, in Python floats: the same IEEE operations in the
        same order (no numpy call overhead per segment), so the same result bit for bit."""
        segments = self._segment_floats()
        best, best_d2, best_along, best_rx, best_ry = 0, math.inf, 0.0, 0.0, 0.0
        for i, (px, py, ux, uy, length) in enumerate(segments):
            rx, ry = x - px, y - py
            along = rx * ux + ry * uy
            t = min(max(along, 0.0), length)
            fx, fy = x - (px + t * ux), y - (py + t * uy)
            d2 = fx * fx + fy * fy
            if d2 < best_d2:  # the first minimum, as argmin
                best, best_d2, best_along, best_rx, best_ry = i, d2, along, rx, ry
        last = len(segments) - 1
        _, _, ux, uy, length = segments[best]
        lo = -math.inf if best == 0 else 0.0
        hi = math.inf if best == last else length
        a = min(max(best_along, lo), hi)
        s = float(self.s[best]) + a
        d = ux * best_ry - uy * best_rx
        return s, d, float(self.seg_heading[best])

    def point_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position ``(..., 2)`` and heading ``(...)`` at arc length ``s (...)``.

        Beyond either end the route continues straight along its end segment.
        """
        s = np.asarray(s, dtype=np.float64)
        seg = np.searchsorted(self.s, s, side="right") - 1
        seg = np.minimum(np.maximum(seg, 0), self.seg_len.size - 1)
        off = s - self.s[seg]
        xy = self.points[seg] + off[..., None] * self.seg_dir[seg]
        return xy, self.seg_heading[seg]


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to ``[-pi, pi)``."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def segment_intersections(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where two polylines cross.

    Args:
        a: ``(P, 2)`` and b: ``(Q, 2)`` polylines, metres.

    Returns:
        ``(ia, ta)`` and ``(ib, tb)`` packed as two ``(M, 2)`` arrays: for each crossing,
        the segment index in ``a`` and the fraction along it, and the same for ``b``.
    """
    p, r = a[:-1], np.diff(a, axis=0)  # (P-1, 2)
    q, s = b[:-1], np.diff(b, axis=0)  # (Q-1, 2)
    denom = r[:, None, 0] * s[None, :, 1] - r[:, None, 1] * s[None, :, 0]  # (P-1, Q-1)
    qp = q[None, :, :] - p[:, None, :]  # (P-1, Q-1, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[..., 0] * s[None, :, 1] - qp[..., 1] * s[None, :, 0]) / denom
        u = (qp[..., 0] * r[:, None, 1] - qp[..., 1] * r[:, None, 0]) / denom
    hit = (np.abs(denom) > 1e-12) & (t >= 0) & (t < 1) & (u >= 0) & (u < 1)
    ia, ib = np.nonzero(hit)
    return np.stack([ia, t[ia, ib]], axis=1), np.stack([ib, u[ia, ib]], axis=1)


def junction_span(route: Route, road_map: RoadMap, radius_m: float) -> tuple[float, float]:
    """Arc-length stretch ``(lo, hi)`` of ``route`` inside the junction (metres): from the
    first conflict zone's entry to the last one's exit, or, without zones, the route points
    within ``radius_m`` (e.g. :data:`JUNCTION_RADIUS_M`) of the junction centre;
    ``(inf, inf)`` when the route never enters it."""
    zones = road_map.conflict_zones
    if zones:
        return (
            min(z.ego_s_m - z.radius_m for z in zones),
            max(z.ego_s_m + z.radius_m for z in zones),
        )
    d = np.hypot(*(route.points - road_map.junction_center).T)
    inside = route.s[d <= radius_m]
    return (float(inside.min()), float(inside.max())) if inside.size else (np.inf, np.inf)


class RouteCache:
    """One :class:`Route` per road map, and its junction span (the road is static within an
    episode, and the planner asks for both every step)."""

    def __init__(self) -> None:
        self._key: int | None = None
        self._route: Route | None = None
        self._spans: dict[tuple[int, float], tuple[float, float]] = {}

    def get(self, road_map: RoadMap) -> Route:
        if self._key != id(road_map.ego_route) or self._route is None:
            self._route = Route(road_map.ego_route)
            self._key = id(road_map.ego_route)
            self._spans = {}
        return self._route

    def junction_span(self, road_map: RoadMap, radius_m: float) -> tuple[float, float]:
        """:func:`junction_span` of the road map's ego route, computed once per route."""
        route = self.get(road_map)
        key = (id(road_map), radius_m)  # the span also depends on the map's zones and centre
        if key not in self._spans:
            self._spans[key] = junction_span(route, road_map, radius_m)
        return self._spans[key]
