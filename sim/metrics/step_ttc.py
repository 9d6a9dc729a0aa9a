"""The ego's minimum time-to-collision *now*, from one snapshot (for the recorder's live plot
and its TTC-breach events; the episode metrics use the full SSM of :mod:`sim.metrics.ssm`).

The same formulas as :mod:`sim.metrics.ssm` (SUMO's SSM device), with one simplification: a foe's
future path is not known at the step, so it is taken as the straight line along its current
heading (``path_m`` long). Per foe within ``range_m`` of the ego:

- **following**: the foe is on the ego route (``|lateral| < ON_PATH_M``) going its way:
  bumper-to-bumper gap along the route over the closing speed (either one following);
- **crossing**: the foe's heading line crosses the ego route ahead at more than
  ``MIN_CROSS_RAD``: conflict areas, entry and exit distances and times as in
  :func:`sim.metrics.ssm.ttc_crossing` (current speeds and decelerations).

Merging encounters (a foe joining the route at a shallow angle) are left to the episode
metrics. Turning foes are measured along their tangent, so their TTC here is approximate;
what this feeds (a plot, an event at the 1.5 s breach level) needs the trend, not the digit.
Cost: a few vectorised ``(M, S)`` operations per step (M foes, S route segments).
"""

from __future__ import annotations

import math

import numpy as np

from sim.geometry.route import Route, wrap_angle
from sim.metrics.ssm import ALIGNED_RAD, MIN_CROSS_RAD, ON_PATH_M, ttc_crossing, ttc_following
from sim.types import Snapshot


def min_ttc_now(
    truth: Snapshot, route: Route, range_m: float = 50.0, path_m: float = 60.0
) -> float:
    """Minimum TTC (seconds) of the ego against every other road user at this step; ``inf``
    when no encounter has a defined TTC (or there is no ego)."""
    if not truth.has_ego or truth.num_agents < 2:
        return math.inf
    e = truth.ego
    exy = truth.xy[e]
    le, we = float(truth.size[e, 0]), float(truth.size[e, 1])
    v_e, a_e = float(truth.speed[e]), float(truth.accel[e])
    others = np.flatnonzero(np.arange(truth.num_agents) != e)
    near = np.hypot(*(truth.xy[others] - exy).T) <= range_m + 10.0
    rows = others[near]
    if rows.size == 0:
        return math.inf
    win = route  # road routes are short polylines (a few segments): no window needed
    s_e = float(win.project(exy)[0])
    fxy, fh = truth.xy[rows], truth.heading[rows]
    v_f, a_f = truth.speed[rows], truth.accel[rows]
    lf, wf = truth.size[rows, 0], truth.size[rows, 1]
    best = math.inf

    # following: foes on the route, going the same way
    s_f, d_f, h_r = win.project(fxy)
    follow = (np.abs(d_f) < ON_PATH_M) & (np.abs(wrap_angle(fh - h_r)) < ALIGNED_RAD)
    if follow.any():
        sf, vf, lff = s_f[follow], v_f[follow], lf[follow]
        ahead = sf > s_e
        gap_ef = (sf - 0.5 * lff) - (s_e + 0.5 * le)  # ego follows the foe
        gap_fe = (s_e - 0.5 * le) - (sf + 0.5 * lff)  # the foe follows the ego
        ttc = np.where(ahead, ttc_following(gap_ef, v_e, vf), ttc_following(gap_fe, vf, v_e))
        gap = np.where(ahead, gap_ef, gap_fe)
        ttc = np.where(gap <= range_m, ttc, np.nan)
        if np.isfinite(ttc).any():
            best = min(best, float(np.nanmin(ttc)))

    # crossing: the foe's heading line against the route segments ahead
    cross = np.flatnonzero(~follow)  # rows into the foe arrays
    if cross.size:
        p, hc = fxy[cross], fh[cross]  # (M, 2), (M,)
        rx, ry = np.cos(hc) * path_m, np.sin(hc) * path_m  # (M,) the heading line
        q, sv, s0 = win.points[:-1], win.points[1:] - win.points[:-1], win.s[:-1]  # (S, ...)
        den = rx[:, None] * sv[:, 1] - ry[:, None] * sv[:, 0]  # (M, S)
        qpx, qpy = q[:, 0] - p[:, 0:1], q[:, 1] - p[:, 1:2]  # (M, S)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (qpx * sv[:, 1] - qpy * sv[:, 0]) / den
            u = (qpx * ry[:, None] - qpy * rx[:, None]) / den
        se_p = s0 + u * win.seg_len  # (M, S) ego arc length at P
        hit = (np.abs(den) > 1e-12) & (t >= 0) & (t <= 1) & (u >= 0) & (u < 1)
        hit &= se_p > s_e - 10.0  # not far behind
        angle = np.abs(wrap_angle(hc[:, None] - win.seg_heading))
        hit &= np.minimum(angle, np.pi - angle) >= MIN_CROSS_RAD
        se_p[~hit] = np.inf
        j = np.argmin(se_p, axis=1)  # first crossing along the ego route
        m = np.arange(p.shape[0])
        ok = np.isfinite(se_p[m, j])
        if ok.any():
            m, j = m[ok], j[ok]
            sp = se_p[m, j]
            sf_p = t[m, j] * path_m  # foe distance from its centre to P
            foe = cross[m]
            vf, af, lfc, wfc = v_f[foe], a_f[foe], lf[foe], wf[foe]
            de = sp - 0.5 * wfc - (s_e + 0.5 * le)
            df = sf_p - 0.5 * we - 0.5 * lfc
            xe, xf = de + wfc + le, df + we + lfc
            in_range = np.abs(de) <= range_m + 10.0
            ttc = ttc_crossing(de, xe, v_e, a_e, df, xf, vf, af)
            ttc = np.where(in_range, ttc, np.nan)
            if np.isfinite(ttc).any():
                best = min(best, float(np.nanmin(ttc)))
    return best
