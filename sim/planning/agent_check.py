"""The planners' agent check: no candidate speed profile may bring the ego's footprint, grown
by its margins, onto a hypothesis of another road user along the route (an "s-t" check).

Split from :mod:`sim.planning.planner` (whose :class:`~sim.planning.planner.SpeedPlanner`
calls it every plan) because it is the one rule that compares every candidate with every
hypothesis at every time step: ``(C, H, T)`` arrays, the planners' largest.
"""

from __future__ import annotations

import numpy as np

from sim.geometry.route import Route
from sim.planning.config import PlannerConfig
from sim.planning.hypotheses import Hypotheses
from sim.planning.route_footprints import on_route


def agent_ok(
    config: PlannerConfig,
    times: np.ndarray,
    s: np.ndarray,
    v: np.ndarray,
    hyp: Hypotheses,
    route: Route,
    ego_size: np.ndarray,
    cautious: bool,
) -> np.ndarray:
    """``(C,)`` True where no hypothesis overlaps the ego footprint grown by the margins.

    Args:
        config: the planner's values (margins m, headways s, ``ttc_keep_s``, ``dt_s``).
        times: ``(T,)`` the plan grid, s.
        s, v: ``(C, T)`` each candidate's centre arc length (m) and speed (m/s).
        hyp: the agents' hypotheses, projected onto ``route`` here.
        route: the stretch of the ego route the ego can reach.
        ego_size: ``(2,)`` ego length and width, m.
        cautious: the fallback's extra along-route margin and longer headway.
    """
    n_c = s.shape[0]
    if hyp.count == 0:
        return np.ones(n_c, dtype=bool)
    c = config
    half_len, half_wid = 0.5 * ego_size[0], 0.5 * ego_size[1]
    fp = on_route(hyp, route, times)
    hs_t, hd_t, ext_t, lat_t, margin_t = fp.s, fp.d, fp.ext, fp.lat, fp.margin  # (H, T)
    # across the route the hypothesis margin counts only up to max_lateral_margin_m
    lat_grow = np.minimum(margin_t, c.max_lateral_margin_m)
    in_corridor = np.abs(hd_t) < half_wid + lat_t + c.lat_margin_m + lat_grow  # (H, T)
    # only hypotheses that enter the corridor can block: (H',) of them
    rows = in_corridor.any(axis=1)
    if not rows.any():
        return np.ones(n_c, dtype=bool)
    hs_t, ext_t, margin_t, in_corridor = (x[rows] for x in (hs_t, ext_t, margin_t, in_corridor))
    ego_rear = s - half_len  # (C, T)
    headway = c.fallback_headway_s if cautious else c.headway_s
    ego_front = s + half_len + c.long_margin_m + headway * v
    # the fallback's extra margin is along the route only: across it, the next lane's
    # traffic is only ~1.4 m away and would otherwise block the ego
    long_t = margin_t + (c.fallback_margin_m if cautious else 0.0)
    a_lo = hs_t - ext_t - long_t  # (H', T)
    a_hi = hs_t + ext_t + long_t
    # agents behind the ego's rear are its followers: not the ego's to avoid; with the
    # overlap's "a_hi >= rear": min(a_hi, hs) >= rear (NaN in either: False)
    rear_test = np.minimum(a_hi, hs_t)
    # time to collision: where the ego closes in on the hypothesis along the route, the
    # gap is at least ttc_keep_s of the closing speed (a queue is approached so that the
    # TTC stays above the breach threshold, not only so that the ego can still stop);
    # only the ego's own share of it: an agent coming towards the ego counts as standing,
    # so standing still always keeps the term at 0
    v_along = _gradient(hs_t, c.dt_s) if hs_t.shape[1] > 1 else 0.0 * hs_t
    closing = np.maximum(v[:, None, :] - np.maximum(v_along, 0.0)[None], 0.0)  # (C, H', T)
    ego_nose = (s + half_len)[:, None, :]
    front = np.maximum(ego_front[:, None, :], ego_nose + c.ttc_keep_s * closing)
    hit = (a_lo[None] <= front) & (rear_test[None] >= ego_rear[:, None, :])
    hit &= in_corridor[None]  # (C, H', T)
    return ~hit.any(axis=(1, 2))


def _gradient(f: np.ndarray, dt: float) -> np.ndarray:
    """``np.gradient(f, dt, axis=1)`` of ``f (H, T)``, ``T >= 2``: central differences inside,
    one-sided at the ends, written out with numpy's own operations (the same values bit for
    bit, without its argument handling, which cost more than the arithmetic here)."""
    out = np.empty_like(f)
    out[:, 1:-1] = (f[:, 2:] - f[:, :-2]) / (2.0 * dt)
    out[:, 0] = (f[:, 1] - f[:, 0]) / dt
    out[:, -1] = (f[:, -1] - f[:, -2]) / dt
    return out
