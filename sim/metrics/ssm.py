"""Surrogate safety measures of the ego against every road user: TTC and PET, SUMO style.

The definitions follow SUMO's SSM device (``MSDevice_SSM``, docs "SSM Device"), so that the
values agree with SUMO's own output on SUMO runs:

- **Following** (the foe is on the ego's path, same direction, within ``range_m``): with the
  bumper-to-bumper gap ``g`` (leader's rear minus follower's front, along the path),
  ``TTC = g / (v_follower - v_leader)`` when the follower is faster (``g <= 0``: 0),
  undefined otherwise. Both "ego follows foe" and "foe follows ego" count.
- **Crossing** (the paths cross at a point ``P``): the conflict area of the ego starts half
  the foe's width before ``P`` along the ego path and is the foe's width long (and
  vice versa); entry distance = front bumper to that start, exit distance = entry + area
  length + own length. Entry and exit times are estimated with the current speed and the
  current deceleration (acceleration counts only when negative; a vehicle that stops short
  never arrives). The vehicle with the earlier estimated entry is the leader; if the
  follower is estimated to enter before the leader exits, ``TTC = follower entry distance /
  follower speed``, else undefined.
- **Merging** (the foe's path joins the ego's path): entry times at the merge point by
  constant-speed extrapolation; if the leader (earlier) is still in the merge point when
  the follower arrives, ``TTC = follower distance / follower speed``; otherwise the
  following TTC after the leader has merged, plus the leader's exit time.
- **PET** at a crossing: follower's (realized) entry time into its conflict area minus the
  leader's (realized) exit time from its own, times interpolated linearly within a step.

Conflict geometry, on ground truth known after the fact:

- *SUMO runs* (the road map has a lane graph and snapshots carry ``lane_of``): crossing and
  merging conflicts come from the two vehicles' lane paths through the junction, as SUMO's
  SSM device computes them (:mod:`sim.metrics.ssm_lanes`: crossing point of the internal lanes minus
  half SUMO's angle-dependent conflict size, the internal-junction waiting point for second
  parts of split movements, plus half the lane-minus-vehicle width; merge at the start of the
  common outgoing lane). A vehicle's path is re-resolved at every step from its current lane
  and route maneuver (a lane change switches it), its position is its lane position.
- *other backends* (highway-env): the ego's route against each foe's realized track
  (extended straight beyond its last position), conflict areas from the other's width.

SUMO tracks only vehicles (bicycles included, pedestrians not); here every road user is
measured, and the agreement check against SUMO's own output
(``tests/sim/loop/test_closed_loop.py::test_ssm_agrees_with_sumo``) compares only the foes
SUMO reports.
``docs/ssm_agreement.md`` gives the rules taken over from ``MSDevice_SSM`` with the case each
fixed, the agreement figures and the cases left.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.geometry.route import Route, segment_intersections, wrap_angle
from sim.metrics.ssm_lanes import LaneGraph, LanePath

ON_PATH_M = 1.0  # |lateral offset| below which a foe is "on" the ego's path
ALIGNED_RAD = np.deg2rad(30.0)  # heading difference below which paths are "the same way"
MIN_CROSS_RAD = np.deg2rad(20.0)  # paths crossing at a shallower angle merge rather than cross
EXTEND_M = 60.0  # foe tracks continue straight this far beyond their ends (> SSM range)


def arrival_time(dist: np.ndarray, speed: np.ndarray, accel: np.ndarray) -> np.ndarray:
    """Time to cover ``dist`` at ``speed`` with deceleration ``min(0, accel)`` (SUMO's
    ``estimateArrivalTime``); 0 where already there, ``inf`` where it stops short."""
    d, v = np.asarray(dist, float), np.asarray(speed, float)
    a = np.minimum(0.0, np.asarray(accel, float))
    with np.errstate(divide="ignore", invalid="ignore"):
        t_const = np.where(v > 0, d / v, np.inf)
        disc = v * v + 2.0 * a * d
        t_dec = np.where(disc >= 0, (-v + np.sqrt(np.maximum(disc, 0.0))) / a, np.inf)
    t = np.where(a < 0, t_dec, t_const)
    return np.where(d <= 0, 0.0, t)


def ttc_following(gap: np.ndarray, v_follower: np.ndarray, v_leader: np.ndarray) -> np.ndarray:
    """SUMO's ``computeTTC``: ``gap / dv`` for a faster follower, 0 at ``gap <= 0``, NaN else."""
    gap, dv = np.asarray(gap, float), np.asarray(v_follower, float) - np.asarray(v_leader, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ttc = np.where(dv > 0, gap / dv, np.nan)
    return np.where(gap <= 0, 0.0, ttc)


def ttc_crossing(
    ego_entry: np.ndarray,
    ego_exit: np.ndarray,
    ego_v: np.ndarray,
    ego_a: np.ndarray,
    foe_entry: np.ndarray,
    foe_exit: np.ndarray,
    foe_v: np.ndarray,
    foe_a: np.ndarray,
) -> np.ndarray:
    """TTC of a crossing encounter (distances in metres from the front bumpers); NaN where
    undefined (no collision course, both already inside, or either has left its area).
    Entry and exit distances have the same shape."""
    # entry and exit in one call each (the same elementwise operations, half the calls)
    te_in, te_out = arrival_time(np.stack((ego_entry, ego_exit)), ego_v, ego_a)
    tf_in, tf_out = arrival_time(np.stack((foe_entry, foe_exit)), foe_v, foe_a)
    not_left = (np.asarray(ego_exit) >= 0) & (np.asarray(foe_exit) >= 0)
    # both stop short of the conflict: SUMO classifies no conflict (no TTC)
    reaches = np.isfinite(te_in) | np.isfinite(tf_in)
    active = not_left & ((te_in > 0) | (tf_in > 0)) & reaches
    ego_leads = te_in < tf_in
    # a collision is predicted only if the follower does arrive before the leader is out
    # (a leader stopping inside its area never leaves: inf)
    foe_hits = np.isfinite(tf_in) & (tf_in <= te_out)
    ego_hits = np.isfinite(te_in) & (te_in <= tf_out)
    foe_ttc = np.where(foe_hits, ttc_following(foe_entry, foe_v, 0.0), np.nan)
    ego_ttc = np.where(ego_hits, ttc_following(ego_entry, ego_v, 0.0), np.nan)
    ttc = np.where(active, np.where(ego_leads, foe_ttc, ego_ttc), np.nan)
    # both inside their conflict areas, neither out: SUMO's COLLISION type, TTC 0
    return np.where(not_left & (te_in == 0) & (tf_in == 0), 0.0, ttc)


def ttc_merging(
    ego_entry: np.ndarray,
    ego_v: np.ndarray,
    ego_len: float,
    foe_entry: np.ndarray,
    foe_v: np.ndarray,
    foe_len: float,
    ego_a: np.ndarray | float = 0.0,
    foe_a: np.ndarray | float = 0.0,
) -> np.ndarray:
    """TTC of a merging encounter (distances to the merge point); NaN where undefined,
    including where both would stop short of the merge point braking as now (``ego_a``,
    ``foe_a``: SUMO then classifies no conflict; the TTC itself uses constant speeds)."""
    de, df = np.asarray(ego_entry, float), np.asarray(foe_entry, float)
    ve, vf = np.asarray(ego_v, float), np.asarray(foe_v, float)
    reaches = np.isfinite(arrival_time(de, ve, ego_a)) | np.isfinite(arrival_time(df, vf, foe_a))
    with np.errstate(divide="ignore", invalid="ignore"):
        te = np.where(ve > 0, de / ve, np.inf)
        tf = np.where(vf > 0, df / vf, np.inf)
        te_x = np.where(ve > 0, (de + ego_len) / ve, np.inf)
        tf_x = np.where(vf > 0, (df + foe_len) / vf, np.inf)
    ego_leads = te < tf
    lead_x, fol_t = np.where(ego_leads, te_x, tf_x), np.where(ego_leads, tf, te)
    fol_d, fol_v = np.where(ego_leads, df, de), np.where(ego_leads, vf, ve)
    lead_v = np.where(ego_leads, ve, vf)
    at_merge = ttc_following(fol_d, fol_v, 0.0)
    with np.errstate(invalid="ignore"):
        after = ttc_following(fol_d - lead_x * fol_v, fol_v, lead_v) + lead_x
    ttc = np.where(lead_x >= fol_t, at_merge, after)
    ok = (de > 0) & (df > 0) & np.isfinite(te) & np.isfinite(tf) & reaches
    return np.where(ok, ttc, np.nan)


def merged_following_ttc(
    ego_entry: np.ndarray,
    ego_v: np.ndarray,
    ego_len: float,
    foe_entry: np.ndarray,
    foe_v: np.ndarray,
    foe_len: float,
) -> np.ndarray:
    """Following TTC once the leader (the one further past the merge point) is on the common
    lane: gap = follower's distance to the merge point + leader's back position past it
    (SUMO's FOLLOWING_LEADER/FOLLOWER across a junction); NaN where it is not closing."""
    de, df = np.asarray(ego_entry, float), np.asarray(foe_entry, float)
    ego_leads = de < df
    gap = np.where(ego_leads, df - de - ego_len, de - df - foe_len)
    with np.errstate(invalid="ignore"):
        return np.where(
            ego_leads, ttc_following(gap, foe_v, ego_v), ttc_following(gap, ego_v, foe_v)
        )


@dataclass(frozen=True)
class Track:
    """One road user over the episode (rows where it was present).

    Attributes:
        agent_id, kind: its id and kind index.
        t: ``(T,)`` seconds; xy ``(T, 2)``; heading, speed, accel ``(T,)``.
        length_m, width_m: footprint.
        path: per row, the lane path the vehicle follows (:mod:`sim.metrics.ssm_lanes`; ``None``
            where unknown), or ``None`` on backends without lanes.
        path_s: ``(T,)`` front-bumper arc length along ``path`` (NaN where unknown).
    """

    agent_id: int
    kind: int
    t: np.ndarray
    xy: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    length_m: float
    width_m: float
    path: tuple[LanePath | None, ...] | None = None
    path_s: np.ndarray | None = None


@dataclass
class Encounter:
    """The ego's encounter with one foe: TTC over time and PET at each crossing."""

    foe_id: int
    kind: int
    t: np.ndarray
    ttc: np.ndarray  # (T,) NaN where undefined
    pets: list[tuple[float, float]] = field(default_factory=list)  # (time, PET)

    @property
    def min_ttc(self) -> float:
        return float(np.nanmin(self.ttc)) if np.isfinite(self.ttc).any() else float("inf")

    @property
    def min_pet(self) -> float:
        return min((p for _, p in self.pets), default=float("inf"))


def track_path(track: Track) -> Route:
    """The foe's realized path (points >= 0.5 m apart), extended straight at both ends."""
    pts = [track.xy[0]]
    for p in track.xy[1:]:
        if np.hypot(*(p - pts[-1])) >= 0.5:
            pts.append(p)
    pts = np.asarray(pts)
    h_end, h_start = track.heading[-1], track.heading[0]
    tail = pts[-1] + EXTEND_M * np.array([np.cos(h_end), np.sin(h_end)])
    head = pts[0] - EXTEND_M * np.array([np.cos(h_start), np.sin(h_start)])
    return Route(np.vstack([head, pts, tail]))


def _first_crossing_time(t: np.ndarray, dist: np.ndarray) -> float:
    """First time ``dist`` (positive before) reaches 0, linearly interpolated; NaN if never."""
    below = np.flatnonzero(dist <= 0)
    if below.size == 0:
        return float("nan")
    i = int(below[0])
    if i == 0:
        return float("nan")  # already inside when first seen: not a measurable passage
    d0, d1 = dist[i - 1], dist[i]
    return float(t[i - 1] + (t[i] - t[i - 1]) * d0 / (d0 - d1))


def _track_conflicts(
    ego_route: Route,
    s_e: np.ndarray,
    foe: Track,
    jf: np.ndarray,
    le: float,
    lf: float,
    we: float,
    wf: float,
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Conflicts from the ego route against the foe's realized track: ``[(kind, ego entry
    distance (T,), foe entry distance (T,))]`` from the front bumpers, metres."""
    path = track_path(foe)
    s_f, _, _ = path.project(foe.xy[jf])
    out = []
    (ia, ta), (ib, tb) = (x.T for x in segment_intersections(ego_route.points, path.points))
    for a_seg, a_t, b_seg, b_t in zip(ia.astype(int), ta, ib.astype(int), tb, strict=True):
        angle = abs(wrap_angle(ego_route.seg_heading[a_seg] - path.seg_heading[b_seg]))
        if min(angle, np.pi - angle) < MIN_CROSS_RAD:
            continue
        se_p = ego_route.s[a_seg] + a_t * ego_route.seg_len[a_seg]
        sf_p = path.s[b_seg] + b_t * path.seg_len[b_seg]
        out.append(
            ("cross", se_p - 0.5 * wf - (s_e + 0.5 * le), sf_p - 0.5 * we - (s_f + 0.5 * lf))
        )
    # merge: where the foe's path comes onto the ego's path going the same way
    ps, pd, ph = ego_route.project(path.points)
    seg_of_point = np.minimum(np.arange(path.points.shape[0]), path.seg_len.size - 1)
    same_way = np.abs(wrap_angle(path.seg_heading[seg_of_point] - ph)) < ALIGNED_RAD
    on = (np.abs(pd) < ON_PATH_M) & same_way
    for k in np.flatnonzero(on[1:] & ~on[:-1]) + 1:
        out.append(("merge", float(ps[k]) - (s_e + 0.5 * le), float(path.s[k]) - (s_f + 0.5 * lf)))
    return out


def traced_after_entry(
    t: np.ndarray, de: np.ndarray, df: np.ndarray, v_e: np.ndarray, v_f: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Entry distances ``(T,)`` as SUMO carries them once either front is in its conflict
    area (``updatePassedEncounter``): the last classified distances minus the distance
    covered since (speed x step, Euler), not re-resolved from lanes (a lane change then
    no longer moves the conflict)."""
    entered = np.flatnonzero((de <= 0) | (df <= 0))
    if entered.size == 0:
        return de, df
    de, df, k0 = de.copy(), df.copy(), int(entered[0])
    step = np.diff(t[k0:])
    de[k0 + 1 :] = de[k0] - np.cumsum(v_e[k0 + 1 :] * step)
    df[k0 + 1 :] = df[k0] - np.cumsum(v_f[k0 + 1 :] * step)
    return de, df


def _lane_conflicts(
    graph: LaneGraph, ego: Track, ie: np.ndarray, foe: Track, jf: np.ndarray
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """SUMO-style conflicts from both lane paths, step by step (a lane change switches the
    path): ``[(kind, ego entry distance (T,), foe entry distance (T,))]``, NaN where the
    step's paths do not meet."""
    n = ie.size
    dist = {k: (np.full(n, np.nan), np.full(n, np.nan)) for k in ("cross", "merge")}
    for k in range(n):
        pe, pf = ego.path[ie[k]], foe.path[jf[k]]
        if pe is None or pf is None:
            continue
        c = graph.conflict(pe, pf, ego.width_m, foe.width_m)
        if c is not None:
            dist[c.kind][0][k] = c.ego_s - ego.path_s[ie[k]]
            dist[c.kind][1][k] = c.foe_s - foe.path_s[jf[k]]
    return [(kind, de, df) for kind, (de, df) in dist.items() if np.isfinite(de).any()]


def _onto_leaders_lane(
    graph: LaneGraph, ego: Track, ie: np.ndarray, foe: Track, jf: np.ndarray, ego_ahead: np.ndarray
) -> np.ndarray:
    """``(T,)`` True where the follower's lane path holds the leader's current lane (or either
    path is unknown): a foe diverging at the junction is no longer followed (SUMO)."""
    ok = np.ones(ie.size, dtype=bool)
    for k in range(ie.size):
        pe, pf = ego.path[ie[k]], foe.path[jf[k]]
        if pe is None or pf is None:
            continue
        if ego_ahead[k]:
            lead, lead_s, follower = pe, ego.path_s[ie[k]], pf
        else:
            lead, lead_s, follower = pf, foe.path_s[jf[k]], pe
        ok[k] = graph.lane_at(lead, lead_s) in follower
    return ok


def encounter(
    ego: Track,
    ego_route: Route,
    foe: Track,
    range_m: float = 50.0,
    graph: LaneGraph | None = None,
    ego_s: np.ndarray | None = None,
) -> Encounter:
    """TTC over the common times and PET at each crossing of ``ego`` with ``foe``.

    With a lane ``graph`` and lane paths on both tracks (SUMO), crossing and merging
    conflicts come from the lane geometry as SUMO computes it (:mod:`sim.metrics.ssm_lanes`);
    otherwise from the ego route against the foe's realized track.

    ``ego_s``: ``(len(ego.t),)`` ``ego_route.project(ego.xy)[0]``, when the caller has it
    (one projection for all foes; each point's projection is its own, so the rows of the
    common times are the same numbers); ``None``: projected here."""
    common, ie, jf = np.intersect1d(ego.t, foe.t, return_indices=True)
    ttc = np.full(common.size, np.nan)
    enc = Encounter(foe.agent_id, foe.kind, common, ttc)
    if common.size == 0:
        return enc
    le, we, lf, wf = ego.length_m, ego.width_m, foe.length_m, foe.width_m
    s_e = ego_route.project(ego.xy[ie])[0] if ego_s is None else ego_s[ie]
    v_e, a_e = ego.speed[ie], ego.accel[ie]
    fxy, v_f, a_f = foe.xy[jf], foe.speed[jf], foe.accel[jf]
    s_fe, d_fe, h_route = ego_route.project(fxy)  # foe on the ego's path
    aligned = np.abs(wrap_angle(foe.heading[jf] - h_route)) < ALIGNED_RAD
    following = (np.abs(d_fe) < ON_PATH_M) & aligned
    ego_ahead = s_e > s_fe
    lanes = graph is not None and ego.path is not None and foe.path is not None
    if lanes:  # SUMO: the follower's lanes must lead onto the leader's lane
        following &= _onto_leaders_lane(graph, ego, ie, foe, jf, ego_ahead)
    gap_ef = (s_fe - 0.5 * lf) - (s_e + 0.5 * le)  # ego follows foe
    gap_fe = (s_e - 0.5 * le) - (s_fe + 0.5 * lf)  # foe follows ego
    follow_ttc = np.where(
        ego_ahead, ttc_following(gap_fe, v_f, v_e), ttc_following(gap_ef, v_e, v_f)
    )
    in_range = np.where(ego_ahead, gap_fe, gap_ef) <= range_m
    ttc[following & in_range] = follow_ttc[following & in_range]

    if lanes:
        cand = _lane_conflicts(graph, ego, ie, foe, jf)
    else:
        cand = _track_conflicts(ego_route, s_e, foe, jf, le, lf, we, wf)
    for kind, de, df in cand:
        with np.errstate(invalid="ignore"):
            if kind == "cross":
                if lanes:
                    de, df = traced_after_entry(common, de, df, v_e, v_f)
                xe, xf = de + wf + le, df + we + lf
                c_ttc = ttc_crossing(de, xe, v_e, a_e, df, xf, v_f, a_f)
                te_in, te_out = _first_crossing_time(common, de), _first_crossing_time(common, xe)
                tf_in, tf_out = _first_crossing_time(common, df), _first_crossing_time(common, xf)
                if np.isfinite([te_in, te_out, tf_in, tf_out]).all():
                    if te_in >= tf_out:
                        enc.pets.append((te_in, te_in - tf_out))
                    elif tf_in >= te_out:
                        enc.pets.append((tf_in, tf_in - te_out))
                    else:
                        enc.pets.append((max(te_in, tf_in), 0.0))
            else:
                c_ttc = ttc_merging(de, v_e, le, df, v_f, lf, a_e, a_f)
                if lanes:  # one already on the common lane: following along the lanes
                    past = (de <= 0) | (df <= 0)
                    after = merged_following_ttc(de, v_e, le, df, v_f, lf)
                    ttc[past] = after[past]
                    c_ttc = np.where(past, np.nan, c_ttc)
            use = ~following & (np.abs(de) <= range_m + 10.0) & np.isfinite(c_ttc)
        ttc[use] = np.fmin(ttc[use], c_ttc[use])
    return enc
