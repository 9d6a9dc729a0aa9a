"""Hypotheses seen from the ego's route: where each footprint lies along and across it on the
plan's time grid (the planners' yielding, crossing and speed checks read these)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from predictors.base import FRAME_DT_S
from sim.geometry.route import Route, wrap_angle
from sim.planning.hypotheses import Hypotheses


@dataclass(frozen=True)
class RouteFootprints:
    """Hypotheses seen from the ego route, on the plan grid ``(H, T)`` (metres).

    Attributes:
        s: arc length of the centre along the route; d: signed lateral offset.
        ext: half extent of the footprint along the route; lat: half extent across it.
        margin: the hypothesis margin.
        rel_heading: heading relative to the route's at the projection, radians in
            ``(-pi, pi]``, at the nearest 2 Hz frame (``None`` unless asked for).
    """

    s: np.ndarray
    d: np.ndarray
    ext: np.ndarray
    lat: np.ndarray
    margin: np.ndarray
    rel_heading: np.ndarray | None = None


def on_route(
    hyp: Hypotheses, route: Route, times: np.ndarray, *, rel_heading: bool = False
) -> RouteFootprints:
    """Project the 2 Hz hypotheses onto ``route`` and interpolate them to ``times (T,)``
    (``rel_heading``: also the relative heading, at the nearest frame)."""
    hs, hd, hh = hyp.projection(route)  # (H, T+1) each, projected once per route
    rel = wrap_angle(hyp.heading - hh)
    cos, sin = np.abs(np.cos(rel)), np.abs(np.sin(rel))
    length, width = hyp.size[:, None, 0], hyp.size[:, None, 1]
    ext = 0.5 * (length * cos + width * sin)
    lat = 0.5 * (length * sin + width * cos)
    idx, idx_hi, w, w_lo = _grid_weights(hyp.xy.shape[1], times)
    # the five quantities interpolated in one pass (the same operations per element)
    x = np.empty((5, *hs.shape))  # (5, H, F)
    x[0], x[1], x[2], x[3], x[4] = hs, hd, ext, lat, hyp.margin
    g = x[:, :, idx] * w_lo + x[:, :, idx_hi] * w  # (5, H, T)
    rel_t = rel[:, np.where(w >= 0.5, idx_hi, idx)] if rel_heading else None
    return RouteFootprints(g[0], g[1], g[2], g[3], g[4], rel_t)


_GridWeights = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
_GRID_WEIGHTS: dict[tuple[int, bytes], _GridWeights] = {}


def _grid_weights(n_frames: int, times: np.ndarray) -> _GridWeights:
    """``(T,)`` left and right frame index, the right weight ``w`` and ``1 - w`` of linear
    interpolation from the 2 Hz frames ``0, 0.5, ... s`` to ``times (T,)`` (the plan grid is
    the same every step: computed once per grid)."""
    key = (n_frames, np.asarray(times, dtype=np.float64).tobytes())
    if key not in _GRID_WEIGHTS:
        t_h = np.arange(n_frames) * FRAME_DT_S
        idx = np.clip(np.searchsorted(t_h, times, side="right") - 1, 0, t_h.size - 2)
        w = (times - t_h[idx]) / FRAME_DT_S
        _GRID_WEIGHTS[key] = (idx, idx + 1, w, 1.0 - w)
    return _GRID_WEIGHTS[key]
