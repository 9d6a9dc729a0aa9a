"""What the planners assume other road users will do: a set of future trajectories.

A hypothesis is one trajectory of one agent at ``t = 0, 0.5, ..., T * 0.5 s`` (now plus the
``T`` predicted frames, ``T = prediction.horizon``, ``TF`` without a prediction) with its
footprint and a safety margin that may grow with time.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from predictors.base import FRAME_DT_S, KINDS, TF, Prediction
from sim.errors import SimError
from sim.geometry.corridor import corridor
from sim.geometry.route import Route, wrap_angle
from sim.planning.config import PlannerConfig
from sim.planning.cover import MAX_SAMPLED_ALTERNATIVES, cover_alternatives
from sim.types import Snapshot


@dataclass(frozen=True)
class Hypotheses:
    """``H`` agent trajectories.

    Attributes:
        xy: ``(H, T + 1, 2)`` positions at 0, 0.5, ... T * 0.5 s, metres.
        heading: ``(H, T + 1)`` radians.
        size: ``(H, 2)`` length and width, metres.
        margin: ``(H, T + 1)`` extra clearance, metres.
        agent_id: ``(H,)`` the agent each hypothesis belongs to.
        in_lane: ``(H,)`` the agent drives in the ego's lane ahead now (a leader).
        primary: ``(H,)`` the agent's main hypothesis (ensemble mean of its most probable
            mode, or constant velocity); the others are alternatives (fallback only).
        trailing: ``(H,)`` the agent goes the ego's way beside or behind it (not ahead of
            its front bumper, within ``TRAILING_LATERAL_M`` of the route).
    """

    xy: np.ndarray
    heading: np.ndarray
    size: np.ndarray
    margin: np.ndarray
    agent_id: np.ndarray
    in_lane: np.ndarray | None = None
    primary: np.ndarray | None = None
    trailing: np.ndarray | None = None

    @property
    def count(self) -> int:
        return int(self.agent_id.shape[0])

    def subset(self, keep: np.ndarray) -> Hypotheses:
        """The hypotheses where ``keep (H,)`` is True."""
        return Hypotheses(
            self.xy[keep],
            self.heading[keep],
            self.size[keep],
            self.margin[keep],
            self.agent_id[keep],
            None if self.in_lane is None else self.in_lane[keep],
            None if self.primary is None else self.primary[keep],
            None if self.trailing is None else self.trailing[keep],
        )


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
    hs, hd, hh = route.project(hyp.xy)  # (H, T+1) each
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


def _headings(xy: np.ndarray, heading0: np.ndarray) -> np.ndarray:
    """``(H, F)`` heading along each trajectory, the current heading where it barely moves.

    Frame ``i`` takes the direction of the last step before it that moved more than 0.2 m,
    else ``heading0``: a forward fill, done as an index selection (no arithmetic)."""
    step = xy[:, 1:] - xy[:, :-1]  # (H, F-1, 2), as np.diff
    moving = np.hypot(step[..., 0], step[..., 1]) > 0.2
    ang = np.arctan2(step[..., 1], step[..., 0])
    n_h, n_f = xy.shape[:2]
    vals = np.empty((n_h, n_f))
    vals[:, 0] = heading0
    vals[:, 1:] = ang
    src = np.zeros((n_h, n_f), dtype=np.intp)
    src[:, 1:] = moving * np.arange(1, n_f)  # column of vals each step offers (0: none)
    np.maximum.accumulate(src, axis=1, out=src)  # the last moving step so far
    return vals[np.arange(n_h)[:, None], src]


def constant_velocity(
    xy: np.ndarray, heading: np.ndarray, speed: np.ndarray, frames: int = TF
) -> np.ndarray:
    """``(A, frames + 1, 2)`` straight-line futures at constant speed at ``0, FRAME_DT_S, ...
    frames * FRAME_DT_S`` seconds (``xy (A, 2)`` metres, ``heading (A,)`` radians, ``speed
    (A,)`` m/s)."""
    vel = np.empty((heading.shape[0], 2))  # (A, 2) m/s
    vel[:, 0] = np.cos(heading) * speed
    vel[:, 1] = np.sin(heading) * speed
    return xy[:, None, :] + vel[:, None, :] * _frame_times(frames)


@functools.cache
def _frame_times(frames: int) -> np.ndarray:
    """``(frames + 1, 1)`` seconds of the 2 Hz frames from now (read-only, built once)."""
    times = (np.arange(frames + 1) * FRAME_DT_S)[:, None]
    times.setflags(write=False)
    return times


VEHICLE_KINDS = np.array([KINDS.index(k) for k in ("car", "truck", "bus", "motorcycle")])
"""Kinds that wait for a committed ego (pedestrians and bicycles keep their prediction)."""


def extend(
    xy: np.ndarray, horizon_s: float, dt_s: float = FRAME_DT_S, max_speed_mps: float = 20.0
) -> np.ndarray:
    """``(H, F', 2)``: trajectories ``xy (H, F, 2)`` sampled every ``dt_s`` from now, continued
    up to ``horizon_s`` (``F' = horizon_s / dt_s + 1``) along the direction of their last step
    with the speed and acceleration of their last two steps, the speed kept in ``[0,
    max_speed_mps]``: an agent predicted to brake comes to a stop (it does not creep on into
    the junction), one predicted to accelerate does so up to the cap."""
    n_h, n_f = xy.shape[:2]
    n_out = max(n_f, int(round(horizon_s / dt_s)) + 1)
    out = np.empty((n_h, n_out, 2))
    out[:, :n_f] = xy
    if n_out > n_f and n_f >= 2:
        step = xy[:, -1] - xy[:, -2]  # (H, 2)
        length = np.hypot(step[:, 0], step[:, 1])
        v_step = length / dt_s  # the last step's mean speed, half a step before its end
        prev = xy[:, -2] - xy[:, -3] if n_f >= 3 else step
        a = (v_step - np.hypot(prev[:, 0], prev[:, 1]) / dt_s) / dt_s  # (H,) m/s^2
        v = np.maximum(v_step + 0.5 * a * dt_s, 0.0)  # the speed at the last frame
        unit = np.where(length[:, None] > 1e-9, step / np.maximum(length, 1e-9)[:, None], 0.0)
        t = np.arange(1, n_out - n_f + 1) * dt_s  # (E,) seconds past the last frame
        # distance covered under v + a t, clamped to [0, max]: integrate on a fine grid
        fine = np.linspace(0.0, t[-1], 8 * t.size + 1)
        speed = np.clip(v[:, None] + a[:, None] * fine[None], 0.0, max(max_speed_mps, 0.0))
        dist = np.concatenate(
            [
                np.zeros((n_h, 1)),
                np.cumsum(0.5 * (speed[:, 1:] + speed[:, :-1]) * np.diff(fine), 1),
            ],
            axis=1,
        )
        covered = dist[:, 8 * np.arange(1, t.size + 1)]  # (H, E) at the frame times
        out[:, n_f:] = xy[:, -1:, :] + covered[..., None] * unit[:, None, :]
    elif n_out > n_f:
        out[:, n_f:] = xy[:, -1:, :]
    return out


def build_hypotheses(
    observed: Snapshot,
    prediction: Prediction | None,
    *,
    conservative: bool,
    config: PlannerConfig,
    route: Route,
    ego_s: float,
    committed: bool = False,
    reach_s: float | None = None,
) -> Hypotheses:
    """Hypotheses of every agent near the ego (not the ego, not its followers).

    Nominal: the ensemble-mean trajectory of each agent's most probable mode (primary).
    Conservative: that primary hypothesis plus every (member, mode) with probability above
    ``config.prob_eps`` (alternatives), all with a margin of ``spread_gain`` times the RMS
    distance of the members from their mean under that mode (capped at
    ``max_spread_margin_m``); the planner adds ``fallback_margin_m`` along the route.
    When the members' modes are not aligned (latent samples or per-member clusters, e.g.
    Trajectron++'s 5 x 10 draws), each agent's alternatives are reduced to at most
    :data:`~sim.planning.cover.MAX_SAMPLED_ALTERNATIVES` representatives that cover the
    others through grown margins (:func:`~sim.planning.cover.cover_alternatives`); aligned
    predictions (GRIP+++, the kinematic baseline, unified clusters) keep every alternative.
    Agents without a prediction: constant velocity (conservative: with ``invalid_margin_m``
    when the prediction is missing altogether or invalid / non-finite for the agent, not
    when the loop simply did not predict it, e.g. beyond its prediction radius).

    ``reach_s``: keep hypotheses that come near the route only when extended beyond the
    horizon at their last velocity up to ``reach_s`` seconds (gap acceptance over the whole
    crossing, :mod:`sim.planning.crossing`).

    ``committed`` (the ego is inside the junction): vehicles standing (slower than
    ``config.waiting_speed_mps``) outside the ego's lane are held where they are instead of
    their predicted start. They wait for the vehicle already in the junction (SUMO's junction
    model, and the law), so an ego that also waited for their predicted start would deadlock
    with them inside the junction (docs/results/design_notes.md). Once one moves faster, its
    prediction counts again.

    The hypotheses cover the prediction's horizon (``T + 1`` frames; constant-velocity ones
    too), any number of modes.

    Raises:
        SimError: the prediction's horizon is shorter than ``config.horizon_s`` (the plan
            would extrapolate it), or its modes are not aligned across members (its
            ensemble mean per mode, the primary hypothesis, is undefined).
    """
    c = config
    frames = TF if prediction is None else prediction.horizon
    if prediction is not None and frames * FRAME_DT_S < c.horizon_s - 1e-9:
        raise SimError(
            f"the prediction covers {frames * FRAME_DT_S:g} s, less than the planner's "
            f"horizon_s {c.horizon_s:g} s"
        )
    e = observed.ego
    rows = np.arange(observed.num_agents - 1)  # every agent but the ego
    rows[e:] += 1
    if rows.size:
        reach = 3.0 * (observed.speed[rows] + c.target_speed_mps) + 20.0
        rel = observed.xy[rows] - observed.xy[e]
        near = np.hypot(rel[:, 0], rel[:, 1]) < reach
        rows = rows[near]
    # where every nearby agent is relative to the ego's lane, projected once: (A,) each
    lane_of = np.zeros(observed.num_agents, bool)
    trailing_of = np.zeros(observed.num_agents, bool)
    if rows.size:
        front_s = ego_s + 0.5 * float(observed.size[e, 0])
        lanes = corridor(observed, route, rows, ego_s, front_s)
        lane_of[rows] = lanes.in_lane
        trailing_of[rows] = lanes.trailing
        rows = rows[~lanes.follower]

    def comes_near(xy: np.ndarray, margin: np.ndarray) -> np.ndarray:
        """``(H,)`` the hypotheses ``xy (H, F, 2)`` with ``margin (H, F)`` come near the
        route window (footprint + margin + slack), within the horizon or, with reach_s,
        extended at their last velocity to reach_s."""
        near_xy = xy if reach_s is None else extend(xy, reach_s)
        return route.near(near_xy, 10.0 + margin.max(axis=1, keepdims=True)).any(axis=1)

    xys: list[np.ndarray] = []
    margins: list[np.ndarray] = []
    rows_of: list[np.ndarray] = []
    primaries: list[np.ndarray] = []
    pred_row = np.full(rows.size, -1)
    # no usable prediction: a fault (no prediction at all, or an invalid / non-finite one)
    # gets the invalid margin; an agent the loop did not predict (out of its radius) not
    doubtful = np.full(rows.size, prediction is None)
    if prediction is not None and prediction.num_agents and rows.size:
        order = prediction.ids.argsort()
        ids = observed.ids[rows]
        # searchsorted is >= 0: only the upper end needs clipping
        pos = np.minimum(prediction.ids[order].searchsorted(ids), order.size - 1)
        pred_row = order[pos]
        pred_row[prediction.ids[pred_row] != ids] = -1
        good = prediction.usable_agents()
        bad = (pred_row >= 0) & ~good[np.maximum(pred_row, 0)]
        doubtful = bad
        pred_row = np.where(bad, -1, pred_row)

    waiting = np.zeros(rows.size, bool)
    if committed and rows.size:
        waiting = (observed.speed[rows] < c.waiting_speed_mps) & ~lane_of[rows]
        waiting &= (observed.kind[rows][:, None] == VEHICLE_KINDS[None, :]).any(axis=1)
    has = (pred_row >= 0) & ~waiting
    if has.any():
        r_obs, r_pred = rows[has], pred_row[has]
        now = observed.xy[r_obs]  # (A, 2)
        traj = prediction.traj[:, r_pred]  # (K, A, Z, T, 2)
        probs = prediction.probs[:, r_pred]  # (K, A, Z)
        full = np.empty((*traj.shape[:3], frames + 1, 2), np.result_type(now, traj))
        full[:, :, :, 0] = now[None, :, None]  # (K, A, Z, T+1, 2): now, then the future
        full[:, :, :, 1:] = traj
        a_idx = np.arange(r_obs.size)
        if prediction.modes_aligned:
            z_star = prediction.top_mode()[r_pred]  # (A,)
            # the member mean of ``full`` (float64 with the current position), not
            # Prediction.mean_traj (the dtype of ``traj``): the planners' numbers stay as were
            mean_z = full.mean(axis=0)  # (A, Z, T+1, 2)
            mean = mean_z[a_idx, z_star]  # (A, T+1, 2)
        else:
            # latent modes or clusters of separately trained members: mode z of one member
            # is not mode z of another, so the primary hypothesis is the mean of each
            # member's own most probable mode
            z_k = np.argmax(probs, axis=-1)  # (K, A)
            tops = full[np.arange(full.shape[0])[:, None], a_idx[None, :], z_k]  # (K, A, T+1, 2)
            mean = tops.mean(axis=0)
        if not conservative:
            xys.append(mean)
            margins.append(np.zeros(mean.shape[:2]))
            rows_of.append(r_obs)
            primaries.append(np.ones(r_obs.size, bool))
        else:
            # RMS distance of the members from their mean (per mode when the modes are
            # aligned, of their own most probable modes otherwise): (A, Z, T+1) / (A, T+1)
            k_i, a_i, z_i = np.nonzero(probs > c.prob_eps)
            if prediction.modes_aligned:
                spread = np.sqrt(np.mean(np.sum((full - mean_z[None]) ** 2, axis=-1), axis=0))
                grow = np.minimum(c.spread_gain * spread, c.max_spread_margin_m)
                grow_primary, grow_alt = grow[a_idx, z_star], grow[a_i, z_i]
            else:
                spread = np.sqrt(np.mean(np.sum((tops - mean[None]) ** 2, axis=-1), axis=0))
                grow_primary = np.minimum(c.spread_gain * spread, c.max_spread_margin_m)
                k_i, a_i, z_i, grow_alt = _covered(
                    full, probs, grow_primary, observed, r_obs, (k_i, a_i, z_i), comes_near
                )
            xys.append(mean)
            margins.append(grow_primary)
            rows_of.append(r_obs)
            primaries.append(np.ones(r_obs.size, bool))
            xys.append(full[k_i, a_i, z_i])
            margins.append(grow_alt)
            rows_of.append(r_obs[a_i])
            primaries.append(np.zeros(a_i.size, bool))
    cv_rows = rows[~has]
    if cv_rows.size:
        speed = np.where(waiting[~has], 0.0, observed.speed[cv_rows])  # waiting: held
        cv = constant_velocity(observed.xy[cv_rows], observed.heading[cv_rows], speed, frames)
        xys.append(cv)
        extra = np.where(doubtful[~has], c.invalid_margin_m if conservative else 0.0, 0.0)
        margins.append(np.repeat(extra[:, None], frames + 1, axis=1))
        rows_of.append(cv_rows)
        primaries.append(np.ones(cv_rows.size, bool))

    if not rows_of:
        empty = np.zeros((0, frames + 1))
        none = np.zeros(0, np.int64)
        no = np.zeros(0, bool)
        return Hypotheses(
            np.zeros((0, frames + 1, 2)), empty, np.zeros((0, 2)), empty, none, no, no, no
        )
    xy = np.concatenate(xys)
    src = np.concatenate(rows_of)
    margin = np.concatenate(margins)
    primary = np.concatenate(primaries)
    keep = comes_near(xy, margin)  # drop hypotheses that never come near the route window
    xy, src, margin, primary = xy[keep], src[keep], margin[keep], primary[keep]
    return Hypotheses(
        xy=xy,
        heading=_headings(xy, observed.heading[src]),
        size=observed.size[src],
        margin=margin,
        agent_id=observed.ids[src].astype(np.int64),
        in_lane=lane_of[src],
        primary=primary,
        trailing=trailing_of[src],
    )


def _covered(
    full: np.ndarray,
    probs: np.ndarray,
    grow: np.ndarray,
    observed: Snapshot,
    r_obs: np.ndarray,
    picked: tuple[np.ndarray, np.ndarray, np.ndarray],
    comes_near: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The alternatives ``picked = (k, a, z)`` of unaligned members (in that order) that
    come near the route, reduced to at most :data:`MAX_SAMPLED_ALTERNATIVES` per agent by
    :func:`~sim.planning.cover.cover_alternatives`, and the margins ``(H, T + 1)`` of all.

    ``full (K, A, Z, T + 1, 2)`` the trajectories from now, ``probs (K, A, Z)``, ``grow (A,
    T + 1)`` the agents' margins, ``r_obs (A,)`` their rows in ``observed``; ``comes_near``
    the final filter of :func:`build_hypotheses` (those it drops are left to it)."""
    k_i, a_i, z_i = picked
    n_a = probs.shape[1]
    if not (np.bincount(a_i, minlength=n_a) > MAX_SAMPLED_ALTERNATIVES).any():
        return k_i, a_i, z_i, grow[a_i]
    xy = full[k_i, a_i, z_i]  # (H, T + 1, 2)
    near = comes_near(xy, grow[a_i])
    big = np.bincount(a_i[near], minlength=n_a) > MAX_SAMPLED_ALTERNATIVES
    if not big.any():
        return k_i, a_i, z_i, grow[a_i]
    # the near alternatives of the agents with too many, padded to (G, n) by agent
    idx = np.flatnonzero(near & big[a_i])
    idx = idx[np.argsort(a_i[idx], kind="stable")]
    agents, start, counts = np.unique(a_i[idx], return_index=True, return_counts=True)
    g_of = np.searchsorted(agents, a_i[idx])
    col = np.arange(idx.size) - start[g_of]
    slots = np.full((agents.size, int(counts.max())), -1)
    slots[g_of, col] = idx
    ok = slots >= 0
    rows = np.where(ok, slots, slots[:, :1])
    heading = _headings(xy[idx], observed.heading[r_obs[a_i[idx]]])
    hd = np.empty((*slots.shape, xy.shape[1]))
    hd[g_of, col] = heading
    hd[~ok] = 0.0
    keep, margin = cover_alternatives(
        xy[rows],
        ok,
        np.where(ok, probs[k_i[rows], a_i[rows], z_i[rows]], -1.0),
        hd,
        observed.size[r_obs[agents]],
        grow[agents],
        limit=MAX_SAMPLED_ALTERNATIVES,
    )
    kept = np.ones(k_i.size, bool)
    kept[idx] = keep[g_of, col]
    out = grow[a_i]
    out[idx] = margin[g_of, col]
    return k_i[kept], a_i[kept], z_i[kept], out[kept]


def mode_hypotheses(
    observed: Snapshot, prediction: Prediction, pred_rows: np.ndarray, obs_rows: np.ndarray
) -> Hypotheses:
    """Every (member, mode) trajectory of some agents as its own hypothesis, margin 0.

    Args:
        observed: the observed snapshot (current positions, headings, sizes).
        prediction: the prediction holding the agents.
        pred_rows: ``(A,)`` the agents' rows in ``prediction``.
        obs_rows: ``(A,)`` the same agents' rows in ``observed``.

    Returns:
        ``H = A * K * Z`` hypotheses in (agent, member, mode) order: hypothesis ``(a * K + k)
        * Z + z`` is now plus ``prediction.traj[k, pred_rows[a], z]`` (``T + 1`` frames), with
        the agent's size and the heading along the trajectory; ``in_lane``, ``primary`` and
        ``trailing`` are left unset (``None``).
    """
    k, _, z, t = prediction.traj.shape[:4]
    a = int(np.asarray(pred_rows).size)
    traj = prediction.traj[:, pred_rows]  # (K, A, Z, T, 2)
    xy = np.empty((a, k, z, t + 1, 2))
    xy[:, :, :, 0] = observed.xy[obs_rows][:, None, None]
    xy[:, :, :, 1:] = traj.transpose(1, 0, 2, 3, 4)
    xy = xy.reshape(a * k * z, t + 1, 2)
    src = np.repeat(np.asarray(obs_rows), k * z)
    return Hypotheses(
        xy=xy,
        heading=_headings(xy, observed.heading[src]),
        size=observed.size[src],
        margin=np.zeros((xy.shape[0], t + 1)),
        agent_id=observed.ids[src].astype(np.int64),
    )
