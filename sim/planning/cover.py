"""A bounded set of hypotheses per agent that covers a larger one: for the fallback planner's
alternatives from predictions of unaligned members (latent samples, per-member clusters),
which would otherwise give it up to 50 trajectories per agent (Trajectron++'s 5 x 10 draws).
:func:`cover_alternatives` reduces padded per-agent sets; :func:`covered_alternatives` applies
it to a prediction's alternatives as :func:`~sim.planning.hypotheses.build_hypotheses` picks
them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sim.errors import SimError
from sim.geometry.route import wrap_angle
from sim.planning.trajectories import headings_along
from sim.types import Snapshot

MAX_SAMPLED_ALTERNATIVES = 10
"""Most alternatives per agent the fallback planner checks from a prediction whose members'
modes are not aligned (latent samples, per-member clusters: Trajectron++, PGP)."""

SELECT_FRAMES = (2, 4, 6)
"""Frames (of ``0, 0.5, ... s``) whose positions choose the representatives: 1, 2 and 3 s."""


def cover_alternatives(
    xy: np.ndarray,
    ok: np.ndarray,
    mass: np.ndarray,
    heading: np.ndarray,
    size: np.ndarray,
    margin: np.ndarray,
    limit: int = MAX_SAMPLED_ALTERNATIVES,
) -> tuple[np.ndarray, np.ndarray]:
    """At most ``limit`` representatives of each agent's alternatives that together cover
    all of them: which to keep, and their grown margins.

    The rule (farthest-point cover, a 2-approximation of the smallest cover radius):

    1. An agent with at most ``limit`` alternatives keeps them all, margins unchanged.
    2. Otherwise its most probable alternative (largest ``mass``; the first on ties) is the
       first representative, and each next one is the alternative farthest from every
       representative so far (positions at :data:`SELECT_FRAMES`, summed squared
       distances), until there are ``limit``. So a draw unlike the others (a rare route, a
       rare speed) is kept as itself, however improbable.
    3. Every alternative belongs to its nearest representative (the first on ties), whose
       margin at frame ``t`` grows to at least the member's margin plus their *cover
       distance* ``|xy_r - xy_m| + 0.5 hypot(L, W) |heading_r - heading_m|``: the member's
       footprint at ``t`` lies inside the representative's grown by that margin (a shift
       plus a turn about the centre, which moves no point by more than the half diagonal
       times the angle).

    So a conflict of a merged alternative is still seen through its representative's margin
    along the route; across it the planners count margins only up to
    ``PlannerConfig.max_lateral_margin_m`` (0.5 m), so a member more than that beside its
    representative is covered across the route only up to it.

    Args:
        xy: ``(A, n, F, 2)`` alternatives of ``A`` agents, metres (``n`` slots per agent).
        ok: ``(A, n)`` bool, the slot holds an alternative.
        mass: ``(A, n)`` probability of each alternative.
        heading: ``(A, n, F)`` radians along each alternative.
        size: ``(A, 2)`` length and width of each agent, metres.
        margin: ``(A, F)`` the agents' margins, metres.
        limit: representatives per agent, at least 1.

    Returns:
        ``keep (A, n)`` bool (a subset of ``ok``, at most ``limit`` per agent) and
        ``margin (A, n, F)``, grown at the representatives.

    Raises:
        SimError: ``limit < 1``, or inconsistent shapes.
    """
    if limit < 1:
        raise SimError(f"cover_alternatives needs limit >= 1, got {limit}")
    n_a, n, n_f = xy.shape[:3]
    if ok.shape != (n_a, n) or mass.shape != (n_a, n) or margin.shape != (n_a, n_f):
        raise SimError(
            f"cover_alternatives: xy {xy.shape}, ok {ok.shape}, mass {mass.shape}, "
            f"margin {margin.shape} disagree"
        )
    keep = ok.copy()
    out = np.repeat(np.asarray(margin, np.float64)[:, None], n, axis=1)  # (A, n, F)
    big = np.flatnonzero(ok.sum(1) > limit)
    if big.size == 0:
        return keep, out
    g = np.arange(big.size)
    okb = ok[big]
    first = np.argmax(np.where(okb, mass[big], -np.inf), axis=1)  # (G,) most probable
    # empty slots repeat the first representative: never the farthest
    slot = np.where(okb, np.arange(n)[None], first[:, None])  # (G, n)
    sel = list(SELECT_FRAMES) if n_f > max(SELECT_FRAMES) else slice(None)
    pts = xy[big[:, None], slot][:, :, sel].reshape(big.size, n, -1)  # (G, n, 2 F')
    sq = np.einsum("gnc,gnc->gn", pts, pts)
    d2 = sq[:, :, None] + sq[:, None, :] - 2.0 * pts @ pts.transpose(0, 2, 1)  # (G, n, n)
    reps = np.empty((big.size, limit), np.intp)
    reps[:, 0] = first
    nearest = d2[g, first]  # (G, n) squared distance to the nearest representative
    for j in range(1, limit):
        reps[:, j] = np.argmax(nearest, axis=1)  # farthest from every representative
        np.minimum(nearest, d2[g, reps[:, j]], out=nearest)
    owner = reps[g[:, None], np.argmin(d2[g[:, None], reps], axis=1)]  # (G, n) slot of rep
    # each member's cover distance from its representative, frame by frame: (M, F)
    gm, sm = np.nonzero(okb)
    ag, rep = big[gm], owner[gm, sm]
    dist = np.linalg.norm(xy[ag, sm] - xy[ag, rep], axis=-1)
    turn = np.abs(wrap_angle(heading[ag, sm] - heading[ag, rep]))
    half_diag = 0.5 * np.hypot(size[ag, 0], size[ag, 1])  # (M,)
    need = margin[ag] + dist + half_diag[:, None] * turn
    grown = out[big].reshape(big.size * n, n_f)
    np.maximum.at(grown, gm * n + rep, need)  # the largest need of each one's members
    out[big] = grown.reshape(big.size, n, n_f)
    kb = np.zeros((big.size, n), bool)
    kb[g[:, None], reps] = True
    keep[big] = kb & okb
    return keep, out


def covered_alternatives(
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
    the final filter of :func:`~sim.planning.hypotheses.build_hypotheses` (those it drops
    are left to it)."""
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
    heading = headings_along(xy[idx], observed.heading[r_obs[a_i[idx]]])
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
