"""The fallback's yielding rule: keep out of a conflict zone while any hypothesis claims it.

A conflict zone (``RoadMap.conflict_zones``) is the stretch ``ego_s +- radius`` of the ego
route; it is *claimed* by an agent hypothesis over the time its footprint (grown by the
hypothesis margin, and along the route by ``fallback_margin_m`` and ``yield_margin_m``) is on
that stretch of the ego's corridor; the claim is widened by ``zone_buffer_s`` on both sides
(a minimum post-encroachment time). The rule applies before the stop line: past it the ego is
in the junction and clears it (the planner's agent check still guards it).
A candidate speed profile is acceptable for a zone when

- the ego never occupies the zone (front bumper past ``entry - stop_margin``, rear bumper
  before the exit) while the zone is claimed, and
- if the zone is still claimed at the end of the horizon and the ego has not entered it by
  then, it can still stop comfortably before it (what happens after the horizon is unknown).

So the ego waits before a zone an agent may reach, and creeps in (at the fallback's junction
speed cap) as soon as the zone is clear for long enough. Zones the ego is already in, or can
no longer stop before comfortably, are committed to and not checked here (braking inside a
zone would leave the ego standing in the crossing traffic); the s-t check of the primary
hypotheses still guards them.

Which hypotheses claim: those of agents that are neither leaders in the ego's lane nor
trailing it (going its way beside or behind it: they have to yield to the ego), and only
those that move (> 1 m over the horizon) of agents whose main hypothesis moves, or whose
centre is inside the zone now; a road user waiting at the kerb or at its red light does not
block the ego, whatever its alternatives say.
"""

from __future__ import annotations

import numpy as np

from sim.geometry.route import Route
from sim.planning.config import PlannerConfig
from sim.planning.hypotheses import Hypotheses
from sim.planning.route_footprints import on_route
from sim.types import ConflictZone

_ZONE_ARRAYS: list[tuple[tuple[ConflictZone, ...], tuple[np.ndarray, ...]]] = []


def zone_arrays(zones: tuple[ConflictZone, ...]) -> tuple[np.ndarray, ...]:
    """``(Zn,)`` each: the zones' stretches ``ego_s - radius`` and ``ego_s + radius`` along
    the route, their centres' x and y and their radii (metres). The zones are the road
    map's, the same every step of an episode: the arrays of the last zones are kept."""
    if _ZONE_ARRAYS and _ZONE_ARRAYS[0][0] is zones:
        return _ZONE_ARRAYS[0][1]
    arrays = (
        np.array([z.ego_s_m - z.radius_m for z in zones]),
        np.array([z.ego_s_m + z.radius_m for z in zones]),
        np.array([float(z.center[0]) for z in zones]),
        np.array([float(z.center[1]) for z in zones]),
        np.array([z.radius_m for z in zones]),
    )
    _ZONE_ARRAYS[:] = [(zones, arrays)]
    return arrays


def zone_claims(
    zones: tuple[ConflictZone, ...],
    hyp: Hypotheses,
    route: Route,
    times: np.ndarray,
    ego_half_width_m: float,
    c: PlannerConfig,
    buffer_s: float,
) -> np.ndarray:
    """``(Zn, T)`` True where a zone is claimed (``buffer_s`` on both sides) at the plan
    times ``(T,)``.

    A hypothesis claims zone ``j`` at time ``t`` when its footprint, projected onto the ego
    route (``route``, a window of it) and grown by its margin (along the route also by
    ``fallback_margin_m`` and ``yield_margin_m``), is inside the ego's corridor (as in the
    planner's agent check) and overlaps the zone's stretch ``[ego_s - radius, ego_s +
    radius]`` of the route.
    """
    n_z, n_t = len(zones), times.size
    none = np.zeros((n_z, n_t), dtype=bool)
    if hyp.count == 0 or not zones:
        return none
    moving = np.hypot(*(hyp.xy[:, -1] - hyp.xy[:, 0]).T) > 1.0  # (H,)
    if hyp.primary is not None:
        # an agent whose main hypothesis stands (waiting at the kerb or its red) claims with
        # none of its alternatives: else every pedestrian waiting at a crossing the ego
        # passes would hold the fallback through the whole green (sumo_cross seed 0: 771
        # steps); once it starts to move its main hypothesis does, a step or two later
        going = np.unique(hyp.agent_id[hyp.primary & moving])
        moving &= (hyp.agent_id[:, None] == going[None, :]).any(axis=1)  # np.isin, cheaper
    active = moving.copy()
    for mask in (hyp.in_lane, hyp.trailing):
        if mask is not None:
            active &= ~mask
    lo, hi, cx, cy, radius = zone_arrays(zones)
    now = hyp.xy[:, 0]  # (H, 2)
    # (H, Zn) centre inside a zone now: it claims even standing
    inside_now = np.hypot(now[:, 0:1] - cx, now[:, 1:2] - cy) <= radius
    if hyp.in_lane is not None:
        inside_now &= ~hyp.in_lane[:, None]
    keep = active | inside_now.any(axis=1)
    if not keep.any():
        return none
    hyp.projection(route)  # all at once: the agent check projects most of them too
    fp = on_route(hyp.subset(keep), route, times)  # (H', T)
    # lateral clearance as in the agent check (the next lane is close); the extra margins
    # are along the route
    lat_grow = np.minimum(fp.margin, c.max_lateral_margin_m)
    in_corridor = np.abs(fp.d) < ego_half_width_m + fp.lat + c.lat_margin_m + lat_grow
    grow = fp.margin + c.fallback_margin_m + c.yield_margin_m
    a_lo, a_hi = fp.s - fp.ext - grow, fp.s + fp.ext + grow  # (H', T)
    overlap = (a_lo[:, None] <= hi[None, :, None]) & (a_hi[:, None] >= lo[None, :, None])
    may = (active[keep][:, None] | inside_now[keep])[:, :, None]  # (H', Zn, 1)
    hit = np.any(overlap & in_corridor[:, None] & may, axis=0)  # (Zn, T)
    if not hit.any():
        return none
    # widen every claimed instant by the buffer on both sides
    dt = float(times[1] - times[0]) if times.size > 1 else 1.0
    return widen(hit, int(round(buffer_s / dt)))


def widen(hit: np.ndarray, k: int) -> np.ndarray:
    """``(Zn, T)`` True where ``hit (Zn, T)`` is True within ``k`` steps either side: the
    number of hits in each window ``[t - k, t + k]`` is positive (the difference of one
    running count)."""
    n_z, n_t = hit.shape
    count = np.zeros((n_z, n_t + 1), dtype=np.int64)
    np.cumsum(hit, axis=1, out=count[:, 1:])  # count[:, i]: hits at steps < i
    t = np.arange(n_t)
    return count[:, np.minimum(t + k + 1, n_t)] > count[:, np.maximum(t - k, 0)]


def zone_ok(
    s: np.ndarray,
    v: np.ndarray,
    zones: tuple[ConflictZone, ...],
    claims: np.ndarray,
    half_len: float,
    checked: np.ndarray,
    c: PlannerConfig,
) -> np.ndarray:
    """``(C,)`` True where candidate profiles ``s, v (C, T)`` respect every checked, claimed
    zone (``checked (Zn,)``: zones ahead the ego can still stop before)."""
    ok = np.ones(s.shape[0], dtype=bool)
    use = checked & claims.any(axis=1)
    if not use.any():
        return ok
    lo, hi, *_ = zone_arrays(zones)
    entry = lo[use] - c.stop_margin_m  # (Zu,)
    exit_ = hi[use]
    front, rear = s + half_len, s - half_len  # (C, T)
    occupied = (front[:, None, :] >= entry[None, :, None]) & (
        rear[:, None, :] <= exit_[None, :, None]
    )  # (C, Zu, T)
    ok &= ~np.any(occupied & claims[use][None], axis=(1, 2))
    late = claims[use][:, -1]  # (Zu,) still claimed at the horizon's end
    if late.any():
        stop_end = front[:, -1] + v[:, -1] ** 2 / (2.0 * c.comfort_decel_mps2)  # (C,)
        entered = front[:, -1][:, None] >= entry[late][None]  # (C, Zl)
        can_stop = stop_end[:, None] <= entry[late][None] + 0.05
        ok &= np.all(entered | can_stop, axis=1)
    return ok
