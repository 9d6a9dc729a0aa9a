"""What the episode's worst TTC moment looked like: who, from where, and what the gate did.

A study that finds more TTC breaches under a gate than under its random twin needs to know
why: a fallback that brakes in front of a follower makes its own near miss (``rear``), a
nominal plan that enters in front of a crossing foe another (``crossing``).
:func:`min_ttc_context` describes the step of the episode's minimum TTC (names as in the
returned dict, all on ground truth):

- ``min_ttc_t_s``: its time since the ego's first step (NaN when TTC was never defined);
- ``min_ttc_with``: the foe's kind (``""`` when none);
- ``min_ttc_geometry``: ``rear`` (the foe behind the ego, their headings within
  :data:`ALIGNED_RAD`: it closes on the ego), ``front`` (the ego closes on the foe ahead) or
  ``crossing`` (any other angle, oncoming included); ``""`` when none;
- ``min_ttc_ego_speed_mps``: the ego's speed then;
- ``min_ttc_in_fallback``: the gate's decision of that step was the fallback;
- ``min_ttc_since_switch_s``: seconds since the last plan switch at or before that step (NaN
  when the plan never switched before it).
"""

from __future__ import annotations

import math

import numpy as np

from predictors.base import KINDS
from sim.metrics.ssm import Encounter, Track
from sim.types import DecisionLog

ALIGNED_RAD = math.radians(45.0)
"""Headings closer than this make a same-direction (rear or front) encounter."""

NONE: dict[str, float | str | bool] = {
    "min_ttc_t_s": math.nan,
    "min_ttc_with": "",
    "min_ttc_geometry": "",
    "min_ttc_ego_speed_mps": math.nan,
    "min_ttc_in_fallback": False,
    "min_ttc_since_switch_s": math.nan,
}


def min_ttc_context(
    per_step: np.ndarray,
    ego: Track,
    encounters: list[Encounter],
    tracks: dict[int, Track],
    decisions: DecisionLog,
) -> dict[str, float | str | bool]:
    """The context of the episode's minimum TTC (see the module docstring).

    Args:
        per_step: ``(T,)`` the minimum TTC over the foes at each of the ego's steps (s, inf
            where undefined), on ``ego.t``.
        ego: the ego's ground-truth track.
        encounters: one per foe, their ``t`` a subset of ``ego.t``.
        tracks: every road user's track by id (the foes' positions are read from it).
        decisions: the episode's gate decisions.
    """
    if per_step.size == 0 or not np.isfinite(per_step).any():
        return dict(NONE)
    i = int(np.argmin(per_step))
    t = float(ego.t[i])
    enc = next(e for e in encounters if _ttc_at(e, t) == per_step[i])
    foe = tracks[enc.foe_id]
    j = int(np.flatnonzero(np.isclose(foe.t, t))[0])
    h = float(ego.heading[i])
    rel = foe.xy[j] - ego.xy[i]
    along = float(rel[0] * math.cos(h) + rel[1] * math.sin(h))
    dpsi = abs(math.remainder(float(foe.heading[j]) - h, math.tau))
    geometry = "crossing" if dpsi >= ALIGNED_RAD else ("rear" if along < 0 else "front")
    fallback, since = _gate_at(decisions, t)
    return {
        "min_ttc_t_s": round(t - float(ego.t[0]), 6),
        "min_ttc_with": KINDS[enc.kind] if 0 <= enc.kind < len(KINDS) else "unknown",
        "min_ttc_geometry": geometry,
        "min_ttc_ego_speed_mps": float(ego.speed[i]),
        "min_ttc_in_fallback": fallback,
        "min_ttc_since_switch_s": since,
    }


def _ttc_at(enc: Encounter, t: float) -> float:
    k = np.flatnonzero(np.isclose(enc.t, t))
    return float(enc.ttc[k[0]]) if k.size and np.isfinite(enc.ttc[k[0]]) else math.inf


def _gate_at(decisions: DecisionLog, t: float) -> tuple[bool, float]:
    """The fallback flag of the last decision at or before ``t`` and the seconds since the
    last switch before it (NaN: none)."""
    fallback, prev, switched = False, None, math.nan
    for td, d in decisions:
        if td > t + 1e-9:
            break
        if prev is not None and d.fallback != prev:
            switched = td
        prev = fallback = d.fallback
    return bool(fallback), round(t - switched, 6) if math.isfinite(switched) else math.nan
