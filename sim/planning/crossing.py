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
  zone while its centre is within the zone's radius plus half its length plus ``margin_m``;
- **the gap** is accepted when no counted hypothesis occupies a zone inside the ego's window
  of that zone. Counted are hypotheses of agents that are neither the ego's leaders nor trailing
  it (they are in its lane, or must yield to it), and that move (more than 1 m over the
  prediction horizon) or stand inside a zone now: a road user waiting at the kerb or at its red
  light does not block the ego;
- **keep clear**: the ego also waits while a vehicle stands or crawls (below
  ``crawl_speed_mps``) in its lane within one ego length plus ``exit_gap_m`` past the last
  zone: it would have to stop inside the junction behind it.

Extending a prediction at constant velocity is the documented assumption beyond the
horizon: a vehicle predicted to keep approaching keeps approaching; one predicted to stop
stays stopped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from predictors.base import FRAME_DT_S, KINDS
from sim.geometry.corridor import corridor
from sim.geometry.route import Route
from sim.planning.hypotheses import Hypotheses
from sim.types import ConflictZone, Snapshot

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
    """

    horizon_s: float = 10.0
    accel_mps2: float = 1.5
    speed_mps: float = 8.0
    buffer_s: float = 1.0
    margin_m: float = 1.0
    exit_gap_m: float = 2.0
    crawl_speed_mps: float = 2.0
    grid_s: float = 0.1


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


def extend(xy: np.ndarray, horizon_s: float, dt_s: float = FRAME_DT_S) -> np.ndarray:
    """``(H, F', 2)``: trajectories ``xy (H, F, 2)`` sampled every ``dt_s`` from now, continued
    at the velocity of their last step up to ``horizon_s`` (``F' = horizon_s / dt_s + 1``)."""
    n_h, n_f = xy.shape[:2]
    n_out = max(n_f, int(round(horizon_s / dt_s)) + 1)
    out = np.empty((n_h, n_out, 2))
    out[:, :n_f] = xy
    if n_out > n_f:
        step = xy[:, -1] - xy[:, -2] if n_f >= 2 else np.zeros((n_h, 2))
        k = np.arange(1, n_out - n_f + 1)[None, :, None]
        out[:, n_f:] = xy[:, -1:, :] + k * step[:, None, :]
    return out


def check_gap(
    observed: Snapshot,
    route: Route,
    zones: tuple[ConflictZone, ...],
    hyp: Hypotheses,
    ego_s: float,
    config: GapConfig | None = None,
) -> GapCheck:
    """May the ego, at arc length ``ego_s`` (its centre, metres) of ``route``, enter now?

    Args:
        observed: what the ego perceives (its row gives speed and size; the keep-clear test
            reads the vehicles ahead).
        route: the ego's route (or a window of it that covers the junction and its exit).
        zones: the road map's conflict zones along the route.
        hyp: the planner's hypotheses (their ``in_lane`` and ``trailing`` masks are used).
        config: the check's numbers.
    """
    c = config or GapConfig()
    if not zones or not observed.has_ego:
        return GapCheck(True)
    e = observed.ego
    half_len = 0.5 * float(observed.size[e, 0])
    v0 = float(observed.speed[e])
    centre = np.array([z.ego_s_m for z in zones])
    radius = np.array([z.radius_m for z in zones])
    exit_s = float((centre + radius).max())
    blocked = _exit_blocked(observed, route, ego_s, exit_s + half_len, half_len, c)  # centre
    if blocked >= 0:
        return GapCheck(False, "keep_clear", blocked)
    if hyp.count == 0:
        return GapCheck(True)
    # the ego's window on each zone: (Zn,) seconds
    t_in = go_times(ego_s, v0, centre - radius - half_len, c.accel_mps2, c.speed_mps)
    t_out = go_times(ego_s, v0, centre + radius + half_len, c.accel_mps2, c.speed_mps)
    lo, hi = t_in - c.buffer_s, t_out + c.buffer_s
    # which hypotheses count
    moving = np.hypot(*(hyp.xy[:, -1] - hyp.xy[:, 0]).T) > 1.0  # (H,)
    zc = np.array([z.center for z in zones], float)  # (Zn, 2)
    reach = radius[None, :] + 0.5 * hyp.size[:, :1] + c.margin_m  # (H, Zn)
    now = hyp.xy[:, 0]
    inside_now = np.hypot(*(now[:, None, :] - zc[None]).transpose(2, 0, 1)) <= reach
    counted = moving | inside_now.any(axis=1)
    for mask in (hyp.in_lane, hyp.trailing):
        if mask is not None:
            counted &= ~mask
    if not counted.any():
        return GapCheck(True)
    rows = np.flatnonzero(counted)
    # the agents' positions on the check's grid, extended beyond the prediction: (H', G, 2)
    xy = extend(hyp.xy[rows], c.horizon_s)
    frame_t = np.arange(xy.shape[1]) * FRAME_DT_S
    grid = np.arange(0.0, c.horizon_s + 1e-9, c.grid_s)
    gx = np.stack([np.interp(grid, frame_t, p) for p in xy[..., 0]])  # (H', G)
    gy = np.stack([np.interp(grid, frame_t, p) for p in xy[..., 1]])
    dist = np.hypot(gx[:, None, :] - zc[None, :, 0, None], gy[:, None, :] - zc[None, :, 1, None])
    occupied = dist <= reach[rows][:, :, None]  # (H', Zn, G)
    in_window = (grid[None, :] >= lo[:, None]) & (grid[None, :] <= hi[:, None])  # (Zn, G)
    meet = occupied & in_window[None]
    if not meet.any():
        return GapCheck(True)
    h, z, _ = np.nonzero(meet)
    first = int(np.argmin(grid[np.nonzero(meet)[2]]))
    return GapCheck(False, "gap", int(hyp.agent_id[rows[h[first]]]), zones[z[first]].movement)


def _exit_blocked(
    observed: Snapshot, route: Route, ego_s: float, clear_s: float, half_len: float, c: GapConfig
) -> int:
    """The id of a slow vehicle ahead of the ego in its lane whose rear is within
    ``exit_gap_m`` of the ego's front once the ego's centre is at ``clear_s`` (its rear out of
    the last zone), or -1."""
    rows = np.flatnonzero(
        (np.arange(observed.num_agents) != observed.ego)
        & np.isin(observed.kind, _VEHICLES)
        & (observed.speed < c.crawl_speed_mps)
    )
    if not rows.size:
        return -1
    lanes = corridor(observed, route, rows, ego_s, ego_s + half_len)
    rear = lanes.s_m - 0.5 * observed.size[rows, 0]
    hit = lanes.in_lane & (lanes.s_m > ego_s) & (rear < clear_s + half_len + c.exit_gap_m)
    return int(observed.ids[rows[hit][0]]) if hit.any() else -1
