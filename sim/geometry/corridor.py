"""The ego's corridor: which agents share its lane, follow it, or trail beside it.

One definition for the planners' hypotheses and the gate's relevance: an agent is *aligned*
when its heading is within 45 degrees of the route's at its projection, *in the ego's lane*
when aligned and within ``LANE_HALF_WIDTH_M`` of the route, a *follower* when in the lane and
behind the ego's centre, and *trailing* when aligned, within ``TRAILING_LATERAL_M`` of the
route and not ahead of the ego's front bumper (it has to yield to the ego).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.geometry.route import Route, wrap_angle
from sim.types import Snapshot

LANE_HALF_WIDTH_M = 2.0
"""Lateral distance from the route within which an aligned agent is in the ego's lane, m."""
TRAILING_LATERAL_M = 5.0
"""Lateral reach of *trailing*: the ego's lane and the next one, metres."""
ALIGNED_RAD = np.pi / 4
"""Largest heading difference to the route of an agent going the ego's way, radians."""


@dataclass(frozen=True)
class Corridor:
    """Where some agents are relative to the ego's route, from one projection.

    Attributes (all ``(A,)`` for the ``A`` rows asked for):
        s_m: arc length of each agent's centre along the route, metres.
        in_lane: aligned and within ``LANE_HALF_WIDTH_M`` of the route.
        follower: in the lane and behind the ego's centre.
        trailing: aligned, within ``TRAILING_LATERAL_M``, not ahead of the ego's front.
    """

    s_m: np.ndarray
    in_lane: np.ndarray
    follower: np.ndarray
    trailing: np.ndarray


def corridor(
    observed: Snapshot, route: Route, rows: np.ndarray, ego_s: float, front_s: float
) -> Corridor:
    """The corridor masks of agents ``rows`` (indices into ``observed``), given the ego's
    centre ``ego_s`` and front bumper ``front_s`` arc lengths in metres."""
    s, d, h = route.project(observed.xy[rows])
    aligned = np.abs(wrap_angle(observed.heading[rows] - h)) < ALIGNED_RAD
    lateral = np.abs(d)
    in_lane = (lateral < LANE_HALF_WIDTH_M) & aligned
    return Corridor(
        s_m=s,
        in_lane=in_lane,
        follower=in_lane & (s < ego_s),
        trailing=aligned & (lateral < TRAILING_LATERAL_M) & (s < front_s),
    )


def followers(observed: Snapshot, route: Route, ego_s: float, rows: np.ndarray) -> np.ndarray:
    """``(len(rows),)`` True for agents behind the ego's centre ``ego_s`` in its lane."""
    return corridor(observed, route, rows, ego_s, ego_s).follower
