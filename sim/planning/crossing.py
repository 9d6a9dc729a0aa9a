"""Gap acceptance over the whole crossing: may the ego enter the junction now?

The planners' s-t check looks 3 s ahead, less than a crossing from a standstill takes, so it
cannot tell whether the ego, once in the junction, will get out before crossing traffic
arrives. This check answers that before the ego enters:

- **the ego's windows**: along a *go* profile (from its current arc length and speed,
  accelerate at ``accel_mps2`` up to ``speed_mps``, then hold) the time each conflict zone is
  occupied by the ego's footprint: from its front reaching ``ego_s - radius`` to its rear
  passing ``ego_s + radius``, widened by ``buffer_s`` on both sides;
- **the agents' windows**: each hypothesis (``sim.planning.hypotheses``), extended beyond the
  prediction horizon at the velocity of its last predicted step up to ``horizon_s``, occupies a
  zone while its footprint, projected onto the ego's route and grown by its margin plus
  ``margin_m`` along the route, is inside the ego's corridor (as in the planner's agent check)
  and overlaps the zone's stretch ``ego_s +- radius`` of the route;
- **the gap** is accepted when no counted hypothesis occupies a zone inside the ego's window
  of that zone. A hypothesis going the ego's way at a zone (heading within ``ALIGNED_RAD`` of
  the route's) does not occupy it: it is a leader or a follower on the ego's path there (a
  right-turner from the opposite arm already in the ego's exit lane ahead of it), for the
  agent check and keep clear; where it is still turning in (a merge), it counts. Counted
  are hypotheses of agents that are neither the ego's leaders nor trailing it (they are in
  its lane, or must yield to it), and that move (more than 1 m over the
  prediction horizon, and observed at ``waiting_speed_mps`` or faster now) or stand inside a
  zone now: a road user waiting at the kerb or at its red light does not block the ego, even
  under a fallback's alternative hypothesis that it might move off; nor, when the caller
  names them (``held``, :mod:`sim.planning.signal_holds`), does a vehicle its red light
  holds;
- **keep clear**: the ego also waits while a vehicle stands or crawls (below
  ``crawl_speed_mps``) in its lane within one ego length plus ``exit_gap_m`` past the last
  zone: it would have to stop inside the junction behind it.

Extending a prediction at constant velocity is the documented assumption beyond the
horizon: a vehicle predicted to keep approaching keeps approaching; one predicted to stop
stays stopped. Only the main hypothesis of each agent counts (with the fallback's wider
margins, buffer and creep speed); the fallback's alternatives (its other members and
maneuvers) act within the plan's horizon, through its yielding rule and agent check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from predictors.base import KINDS
from sim.geometry.corridor import corridor
from sim.geometry.route import Route
from sim.planning.hypotheses import Hypotheses
from sim.planning.route_footprints import on_route
from sim.planning.trajectories import extend
from sim.types import ConflictZone, Snapshot

ALIGNED_RAD = np.deg2rad(30.0)
"""An agent heading within this of the route's direction goes the ego's way (as the SSM's
``ALIGNED_RAD``)."""
_VEHICLES = np.array([KINDS.index(k) for k in ("car", "truck", "bus", "motorcycle")])


@dataclass(frozen=True)
class GapConfig:
    """The numbers of the check (seconds, metres, m/s, m/s^2).

    Attributes:
        horizon_s: how far the agents' hypotheses are extended, seconds.
        accel_mps2: the ego's acceleration on its go profile.
        speed_mps: the ego's speed cap on its go profile.
        buffer_s: time kept between an agent's and the ego's occupancy of a zone.
        margin_m: clearance added to an agent's half length around a zone.
        exit_gap_m: room kept past the last zone beyond one ego length (keep clear).
        crawl_speed_mps: a vehicle slower than this past the exit blocks it.
        grid_s: time step of the occupancy check.
        lat_margin_m, max_lateral_margin_m: the corridor test of the planner's agent check
            (clearance across the route, and how much of a hypothesis margin counts there).
        waiting_speed_mps: an agent observed slower than this outside the zones is waiting:
            its hypotheses do not block (the check runs again every step, so the ego does not
            enter once it moves off).
    """

    horizon_s: float = 10.0
    accel_mps2: float = 1.5
    speed_mps: float = 8.0
    buffer_s: float = 1.0
    margin_m: float = 1.0
    exit_gap_m: float = 2.0
    crawl_speed_mps: float = 2.0
    grid_s: float = 0.1
    lat_margin_m: float = 0.4
    max_lateral_margin_m: float = 0.5
    waiting_speed_mps: float = 0.5


@dataclass(frozen=True)
class GapCheck:
    """The verdict.

    Attributes:
        clear: the ego may enter.
        reason: ``"clear"``, ``"gap"`` (an agent would meet the ego in a zone) or
            ``"keep_clear"`` (the exit has no room).
        agent_id: the blocking agent, -1 when none.
        zone: the movement of the zone where they would meet, ``""`` when none.
    """

    clear: bool
    reason: str = "clear"
    agent_id: int = -1
    zone: str = ""


def go_times(
    s0: float, v0: float, targets: np.ndarray, accel_mps2: float, speed_mps: float
) -> np.ndarray:
    """``(M,)`` seconds until arc length ``targets (M,)`` is reached from ``s0`` at ``v0``,
    accelerating at ``accel_mps2`` up to ``speed_mps`` (0 for targets already behind)."""
    v0 = max(0.0, v0)
    vmax = max(speed_mps, v0)
    d = np.maximum(np.asarray(targets, float) - s0, 0.0)
    if accel_mps2 <= 0.0:
        return np.where(d > 0, d / max(v0, 1e-6), 0.0)
    t_ramp = (vmax - v0) / accel_mps2
    d_ramp = v0 * t_ramp + 0.5 * accel_mps2 * t_ramp**2
    t_in_ramp = (np.sqrt(v0**2 + 2.0 * accel_mps2 * np.minimum(d, d_ramp)) - v0) / accel_mps2
    return np.where(d <= d_ramp, t_in_ramp, t_ramp + (d - d_ramp) / max(vmax, 1e-6))


def check_gap(
    observed: Snapshot,
    route: Route,
    zones: tuple[ConflictZone, ...],
    hyp: Hypotheses,
    ego_s: float,
    config: GapConfig | None = None,
    held: np.ndarray | None = None,
) -> GapCheck:
    """May the ego, at arc length ``ego_s`` (its centre, metres) of ``route``, enter now?

    Args:
        observed: what the ego perceives (its row gives speed and size; the keep-clear test
            reads the vehicles ahead).
        route: the ego's route (or a window of it that covers the junction and its exit).
        zones: the road map's conflict zones along the route.
        hyp: the planner's hypotheses (their ``in_lane`` and ``trailing`` masks are used).
        config: the check's numbers.
        held: ids of agents taken to stop at their red light (not counted), or ``None``.
    """
    c = config or GapConfig()
    if not zones or not observed.has_ego:
        return GapCheck(True)
    e = observed.ego
    half_len = 0.5 * float(observed.size[e, 0])
    centre = np.array([z.ego_s_m for z in zones])
    radius = np.array([z.radius_m for z in zones])
    exit_s = float((centre + radius).max())
    blocked = _exit_blocked(observed, route, ego_s, exit_s + half_len, half_len, c)  # centre
    if blocked >= 0:
        return GapCheck(False, "keep_clear", blocked)
    if hyp.count == 0:
        return GapCheck(True)
    # each agent's main hypothesis only: a fallback's alternatives (its every likely member
    # and maneuver) act within the plan's horizon, through its yielding rule and agent check;
    # counted over the whole crossing, every moving agent's least likely turn left a busy
    # junction no gap at all (the fallback waited 120 s at its stop line on 6 of 6 seeds,
    # within the 3 s horizon too on 4 of 4)
    counted = np.ones(hyp.count, bool) if hyp.primary is None else hyp.primary.copy()
    for mask in (hyp.in_lane, hyp.trailing):
        if mask is not None:
            counted &= ~mask
    if held is not None and len(held):
        counted &= ~(hyp.agent_id[:, None] == np.asarray(held)[None]).any(axis=1)
    if not counted.any():
        return GapCheck(True)
    rows = np.flatnonzero(counted)
    meet = zone_meetings(observed, route, zones, hyp, rows, ego_s, c)
    if not meet.any():
        return GapCheck(True)
    h, z, g = np.nonzero(meet)
    first = int(np.argmin(g))
    return GapCheck(False, "gap", int(hyp.agent_id[rows[h[first]]]), zones[z[first]].movement)


def zone_meetings(
    observed: Snapshot,
    route: Route,
    zones: tuple[ConflictZone, ...],
    hyp: Hypotheses,
    rows: np.ndarray,
    ego_s: float,
    config: GapConfig,
) -> np.ndarray:
    """``(len(rows), Zn, G)`` True where hypothesis ``rows[i]`` occupies zone ``j`` at grid
    time ``g`` (``g * grid_s`` seconds from now) inside the ego's window of that zone: the
    gap check's test of one hypothesis (see the module docstring), without its choice of
    which hypotheses count (:func:`check_gap` leaves out leaders and trailing agents).

    The ego's window comes from its go profile from ``ego_s`` (its centre, metres) at its
    observed speed; a hypothesis occupies a zone only when it moves (more than 1 m over the
    prediction horizon, and its agent observed at ``config.waiting_speed_mps`` or faster) or
    stands inside the zone now.
    """
    c = config
    e = observed.ego
    half_len = 0.5 * float(observed.size[e, 0])
    v0 = float(observed.speed[e])
    centre = np.array([z.ego_s_m for z in zones])
    radius = np.array([z.radius_m for z in zones])
    # the ego's window on each zone: (Zn,) seconds
    lo_s, hi_s = centre - radius, centre + radius
    t_in = go_times(ego_s, v0, lo_s - half_len, c.accel_mps2, c.speed_mps)
    t_out = go_times(ego_s, v0, hi_s + half_len, c.accel_mps2, c.speed_mps)
    grid = np.arange(0.0, c.horizon_s + 1e-9, c.grid_s)  # (G,)
    in_window = (grid[None, :] >= t_in[:, None] - c.buffer_s) & (
        grid[None, :] <= t_out[:, None] + c.buffer_s
    )  # (Zn, G)
    if rows.size == 0:
        return np.zeros((0, centre.size, grid.size), bool)
    fp = on_route(_extended(hyp, rows, c.horizon_s, route), route, grid, rel_heading=True)
    # as the planner's agent check: inside the ego's corridor, the margin counting across
    # the route only up to max_lateral_margin_m (the next lane is close)
    half_wid = 0.5 * float(observed.size[e, 1])
    lat_grow = np.minimum(fp.margin, c.max_lateral_margin_m)
    in_corridor = np.abs(fp.d) < half_wid + fp.lat + c.lat_margin_m + lat_grow
    grow = fp.margin + c.margin_m
    a_lo, a_hi = fp.s - fp.ext - grow, fp.s + fp.ext + grow
    # going the ego's way there (within ALIGNED_RAD of the route's heading) the agent is a
    # leader or a follower on the ego's path, not crossing traffic: the agent check keeps
    # the ego's distance to a leader, keep clear its room past the exit
    crossing_now = np.abs(fp.rel_heading) > ALIGNED_RAD
    occupied = (
        (a_lo[:, None] <= hi_s[None, :, None])
        & (a_hi[:, None] >= lo_s[None, :, None])
        & (in_corridor & crossing_now)[:, None]
    )  # (H', Zn, G)
    # a road user waiting at the kerb or its red light does not block; one standing in a
    # zone does
    moving = np.hypot(*(hyp.xy[rows, -1] - hyp.xy[rows, 0]).T) > 1.0
    moving &= _speed_of(observed, hyp.agent_id[rows]) >= c.waiting_speed_mps
    occupied &= (moving | occupied[:, :, 0].any(axis=1))[:, None, None]
    return occupied & in_window[None]


def _speed_of(observed: Snapshot, ids: np.ndarray) -> np.ndarray:
    """``(len(ids),)`` observed speed of each agent id, m/s (``inf`` for ids not observed)."""
    order = observed.ids.argsort()
    pos = np.minimum(observed.ids[order].searchsorted(ids), max(order.size - 1, 0))
    rows = order[pos] if order.size else np.zeros(0, np.int64)
    hit = observed.ids[rows] == ids if order.size else np.zeros(ids.size, bool)
    return np.where(hit, observed.speed[rows] if order.size else 0.0, np.inf)


def _extended(hyp: Hypotheses, rows: np.ndarray, horizon_s: float, route: Route) -> Hypotheses:
    """Hypotheses ``rows`` continued at their last velocity, heading and margin, with their
    projection onto ``route`` (the kept one of ``hyp`` for the frames it has, only the
    extension's frames projected anew: each point projects on its own)."""
    n_f = hyp.xy.shape[1]
    xy = extend(hyp.xy[rows], horizon_s)
    extra = xy.shape[1] - n_f

    def hold(a: np.ndarray) -> np.ndarray:
        return np.concatenate([a, np.repeat(a[:, -1:], extra, axis=1)], axis=1)

    s, d, h = (x[rows] for x in hyp.projection(route))
    if extra:
        s_e, d_e, h_e = route.project(xy[:, n_f:])
        s, d, h = (np.concatenate([a, b], axis=1) for a, b in ((s, s_e), (d, d_e), (h, h_e)))
    out = Hypotheses(
        xy, hold(hyp.heading[rows]), hyp.size[rows], hold(hyp.margin[rows]), hyp.agent_id[rows]
    )
    out.keep_projection(route, s, d, h)
    return out


def _exit_blocked(
    observed: Snapshot, route: Route, ego_s: float, clear_s: float, half_len: float, c: GapConfig
) -> int:
    """The id of a slow vehicle ahead of the ego in its lane whose rear is within
    ``exit_gap_m`` of the ego's front once the ego's centre is at ``clear_s`` (its rear out of
    the last zone), or -1."""
    rows = np.flatnonzero(
        (np.arange(observed.num_agents) != observed.ego)
        & (observed.kind[:, None] == _VEHICLES[None, :]).any(axis=1)  # np.isin, cheaper
        & (observed.speed < c.crawl_speed_mps)
    )
    if not rows.size:
        return -1
    lanes = corridor(observed, route, rows, ego_s, ego_s + half_len)
    rear = lanes.s_m - 0.5 * observed.size[rows, 0]
    hit = lanes.in_lane & (lanes.s_m > ego_s) & (rear < clear_s + half_len + c.exit_gap_m)
    return int(observed.ids[rows[hit][0]]) if hit.any() else -1
