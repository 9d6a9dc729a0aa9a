"""Which road users their red light holds: for the gap check over the whole crossing.

The gap check (:mod:`sim.planning.crossing`) extends each agent's main hypothesis at its last
velocity up to 10 s: a car approaching its red at 13 m/s, 50 m out, is extended straight
through the junction, and held the ego at its line through its own green (sumo_cross seed
1001: 552 steps of ``gap`` for cars, most of them facing red). The signals are known to the
ego (``Snapshot.signal_xy``, ``Snapshot.signal_state``: what a connected vehicle receives in
the junction's SPaT message), so a vehicle that faces a red head it can still stop before
comfortably is taken to stop there: it does not cross while the ego does. This holds only
while the ego's own SPaT rule (``PlannerConfig.spat``) lets it enter no later than it can
clear the junction before its red, i.e. before the crossing flows' green in a program
without overlapping greens (the presets').

A head is the agent's when it is ahead of it (``0 < along < MAX_AHEAD_M``), within
``LANE_HALF_WIDTH_M`` across its heading, and nearer the junction centre than the agent (it
has not passed it); where several links share the lane end (one per movement) every one of
them must show a stop state. Red runners who cannot stop comfortably are not held; those who
could but do not (a share at shift level 1) are the agent check's (the 3 s predictions).
"""

from __future__ import annotations

import numpy as np

from predictors.base import KINDS
from sim.types import Snapshot

SIGNAL_KINDS = np.array([KINDS.index(k) for k in ("car", "truck", "bus", "motorcycle", "bicycle")])
"""Road users that obey the vehicle signal heads (pedestrians have their own, and the gap
check already lets those waiting at a kerb pass)."""
MAX_AHEAD_M = 100.0
LANE_HALF_WIDTH_M = 1.6
SAME_HEAD_M = 0.5  # heads of one lane end (its movements' links) stand at one point
STOP_STATES = ("r", "R", "u")


def held_at_red(
    observed: Snapshot, ids: np.ndarray, junction_xy: np.ndarray, stop_decel_mps2: float
) -> np.ndarray:
    """``(len(ids),)`` True where agent ``ids[i]`` is a vehicle facing a stop-state head of
    its lane (see the module docstring) that it can stop before at ``stop_decel_mps2``
    (speed squared over twice it, from its centre, not beyond the head). Ids not observed
    are not held."""
    out = np.zeros(len(ids), bool)
    heads, states = observed.signal_xy, observed.signal_state
    if not len(ids) or not heads.shape[0]:
        return out
    rows = np.array([observed.index_of(int(i)) for i in ids])
    ok = rows >= 0
    ok[ok] &= (observed.kind[rows[ok]][:, None] == SIGNAL_KINDS[None]).any(axis=1)
    if not ok.any():
        return out
    r = rows[ok]
    xy, h, v = observed.xy[r], observed.heading[r], observed.speed[r]
    u = np.stack([np.cos(h), np.sin(h)], axis=-1)  # (A, 2)
    rel = heads[None] - xy[:, None]  # (A, M, 2)
    along = (rel * u[:, None]).sum(-1)
    across = rel[..., 0] * u[:, None, 1] - rel[..., 1] * u[:, None, 0]
    centre = np.asarray(junction_xy, float)
    not_passed = np.hypot(*(heads - centre).T)[None] < np.hypot(*(xy - centre).T)[:, None]
    mine = (along > 0) & (along < MAX_AHEAD_M) & (np.abs(across) < LANE_HALF_WIDTH_M) & not_passed
    near = np.where(mine, along, np.inf).min(axis=1)  # (A,) its lane end
    has = np.isfinite(near)
    at_end = mine & (along <= near[:, None] + SAME_HEAD_M)  # every link of that lane end
    stop = np.isin(states, STOP_STATES)[None]
    all_stop = np.all(~at_end | stop, axis=1)
    can_stop = v**2 / (2.0 * stop_decel_mps2) <= near
    out[np.flatnonzero(ok)] = has & all_stop & can_stop
    return out
