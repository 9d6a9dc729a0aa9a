"""The data-collection ego driver: IDM towards the target speed along the ego route.

:class:`SpeedKeeper` is an ego controller of the closed loop (the :class:`~sim.planning.
planner.Planner` protocol), used by ``predguard collect`` instead of the nominal/fallback
planners: the collection needs an ego that drives through the junction like ordinary
traffic, not one under test. It follows the nearest leader within ``lane_half_width_m`` of
the route ahead and stops at the stop line when its signal is red or yellow (and it can still
stop comfortably); it ignores crossing traffic and predictions.
"""

from __future__ import annotations

import numpy as np

from predictors.base import Prediction
from scenarios.spec import Behavior
from sim.geometry.route import RouteCache
from sim.planning.planner import PlanResult
from sim.types import GateDecision, RoadMap, Snapshot

STOP_LOOKAHEAD_M = 80.0
"""The stop line counts as a leader only closer than this, metres."""


class SpeedKeeper:
    """IDM along the ego route, on the observed snapshot (the ego's own state is exact).

    Args:
        target_speed_mps: IDM desired speed ``v0``, m/s (> 0).
        behavior: the scenario's behaviour section: ``accel_mps2`` (IDM ``a``),
            ``decel_mps2`` (comfortable ``b``, at most 3 m/s^2), ``min_gap_m`` (``s0``, at
            least 2 m), ``tau_s`` (time headway ``T``, at least 1 s).
        lane_half_width_m: an agent whose centre is this close to the route counts as in
            the ego's lane, metres.

    The command is clipped to ``[-2 b, a]`` m/s^2.
    """

    name = "speed_keeper"

    def __init__(
        self, target_speed_mps: float, behavior: Behavior, lane_half_width_m: float = 1.8
    ) -> None:
        if not target_speed_mps > 0:
            raise ValueError(f"target speed must be > 0 m/s, got {target_speed_mps}")
        self.v0 = float(target_speed_mps)
        self.a = float(behavior.accel_mps2)
        self.b = min(float(behavior.decel_mps2), 3.0)
        self.s0 = max(float(behavior.min_gap_m), 2.0)
        self.T = max(float(behavior.tau_s), 1.0)
        self.half_width = float(lane_half_width_m)
        self._routes = RouteCache()

    def reset(self) -> None:
        """Nothing carries over between steps; kept for the planner protocol."""

    def plan(
        self,
        observed: Snapshot,
        road_map: RoadMap,
        prediction: Prediction | None,
        gate: GateDecision,
    ) -> PlanResult:
        """The IDM command for this step (``prediction`` and ``gate`` are ignored)."""
        if not observed.has_ego:
            z = np.zeros(1)
            return PlanResult(0.0, z, z, np.zeros((1, 2)), -1, "no_ego")
        e = observed.ego
        v = float(observed.speed[e])
        free = self.a * (1.0 - (v / self.v0) ** 4)
        if road_map.ego_route.shape[0] < 2:
            return self._result(float(np.clip(free, -self.b, self.a)), observed, 0.0, "free")
        route = self._routes.get(road_map)
        s, d, _ = route.project(observed.xy)
        s_ego = float(s[e])
        others = np.arange(observed.num_agents) != e
        ahead = (np.abs(d) < self.half_width) & (s > s_ego) & others
        gaps = list(s[ahead] - s_ego - observed.size[ahead, 0])
        speeds = list(observed.speed[ahead])
        leader = ["agent"] * len(gaps)
        stop_gap = float(road_map.ego_stop_s_m) - s_ego
        # red: stop; yellow or unknown: stop only where it is comfortable
        must_stop = observed.ego_signal == "r" or v * v / (2.0 * self.b) < stop_gap
        signal_ahead = observed.ego_signal in ("r", "y", "u")
        if signal_ahead and 0.0 < stop_gap < STOP_LOOKAHEAD_M and must_stop:
            gaps.append(stop_gap)
            speeds.append(0.0)
            leader.append("stop_line")
        if not gaps:
            return self._result(float(np.clip(free, -self.b, self.a)), observed, s_ego, "free")
        i = int(np.argmin(gaps))
        gap, dv = max(gaps[i], 0.1), v - speeds[i]
        s_star = self.s0 + max(0.0, v * self.T + v * dv / (2.0 * np.sqrt(self.a * self.b)))
        acc = self.a * (1.0 - (v / self.v0) ** 4 - (s_star / gap) ** 2)
        return self._result(float(np.clip(acc, -2.0 * self.b, self.a)), observed, s_ego, leader[i])

    @staticmethod
    def _result(accel: float, observed: Snapshot, s_ego: float, reason: str) -> PlanResult:
        """A one-point plan (the IDM plans no horizon): the current speed and position."""
        e = observed.ego
        return PlanResult(
            accel,
            np.array([float(observed.speed[e])]),
            np.array([s_ego]),
            observed.xy[e][None].astype(np.float64),
            -1,
            reason,
        )
