"""What the planners assume other road users will do: a set of future trajectories.

A hypothesis is one trajectory of one agent at ``t = 0, 0.5, ..., T * 0.5 s`` (now plus the
``T`` predicted frames, ``T = prediction.horizon``, ``TF`` without a prediction) with its
footprint and a safety margin that may grow with time.

This module builds the planners' hypotheses (:func:`build_hypotheses`: a primary one per
agent, and the fallback's alternatives); around it: :mod:`sim.planning.trajectories`
(constant-velocity futures, extension past the horizon, headings along a trajectory),
:mod:`sim.planning.cover` (the bounded set of sampled alternatives),
:mod:`sim.planning.route_footprints` (hypotheses seen from the ego's route) and
:mod:`sim.planning.mode_hypotheses` (every member's every mode, for the task gate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from predictors.base import FRAME_DT_S, KINDS, TF, Prediction
from sim.errors import SimError
from sim.geometry.corridor import corridor
from sim.geometry.route import Route
from sim.planning.config import PlannerConfig
from sim.planning.cover import covered_alternatives
from sim.planning.trajectories import constant_velocity, extend, headings_along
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

    The last :meth:`projection` onto a route is kept (not a field: ``dataclasses.replace``
    and ``fields`` do not see it, so a copy with other arrays never inherits it), so that
    the planner's checks, which all project onto the same route window, project each
    hypothesis once per step; :meth:`subset` carries its rows over. The arrays are not to be
    changed in place (the planners never do).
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

    def projection(self, route: Route) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``route.project(self.xy)``: arc length, lateral offset and route heading ``(H, T +
        1)`` each, computed once per route object (the route is compared by identity: a
        projection onto another route, or another window of it, is computed afresh and
        replaces the kept one). Each point projects on its own, so a kept projection of a
        larger set, sliced, is the same bit for bit."""
        kept = self.kept_projection
        if kept is not None and kept[0] is route:
            return kept[1], kept[2], kept[3]
        s, d, h = route.project(self.xy)
        self.keep_projection(route, s, d, h)
        return s, d, h

    @property
    def kept_projection(self) -> tuple[Route, np.ndarray, np.ndarray, np.ndarray] | None:
        """``(route, s, d, heading)`` of the kept projection, or ``None``."""
        return self.__dict__.get("_projected")

    def keep_projection(self, route: Route, s: np.ndarray, d: np.ndarray, h: np.ndarray) -> None:
        """Keep ``route.project(self.xy)`` (``(H, T + 1)`` each), computed by the caller."""
        object.__setattr__(self, "_projected", (route, s, d, h))  # a cache, not a field

    def subset(self, keep: np.ndarray) -> Hypotheses:
        """The hypotheses where ``keep (H,)`` is True (with the rows of a kept projection)."""
        kept = self.kept_projection
        out = Hypotheses(
            self.xy[keep],
            self.heading[keep],
            self.size[keep],
            self.margin[keep],
            self.agent_id[keep],
            None if self.in_lane is None else self.in_lane[keep],
            None if self.primary is None else self.primary[keep],
            None if self.trailing is None else self.trailing[keep],
        )
        if kept is not None:
            out.keep_projection(kept[0], kept[1][keep], kept[2][keep], kept[3][keep])
        return out


VEHICLE_KINDS = np.array([KINDS.index(k) for k in ("car", "truck", "bus", "motorcycle")])
"""Kinds that wait for a committed ego (pedestrians and bicycles keep their prediction)."""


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
        slack = 10.0 + margin.max(axis=1, keepdims=True)  # (H, 1)
        near = route.near(xy, slack).any(axis=1)
        if reach_s is None or near.all():
            return near
        # only the hypotheses not near within the horizon need the extension (it is the
        # same row by row however many rows are extended)
        far = np.flatnonzero(~near)
        ext = extend(xy[far], reach_s)[:, xy.shape[1] :]
        near[far] = route.near(ext, slack[far]).any(axis=1)
        return near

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
                k_i, a_i, z_i, grow_alt = covered_alternatives(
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
        heading=headings_along(xy, observed.heading[src]),
        size=observed.size[src],
        margin=margin,
        agent_id=observed.ids[src].astype(np.int64),
        in_lane=lane_of[src],
        primary=primary,
        trailing=trailing_of[src],
    )
