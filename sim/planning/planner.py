"""Longitudinal planners for the ego: a nominal one and a conservative fallback.

Both plan speed along the ego route (``RoadMap.ego_route``) by sampling candidate
acceleration profiles over a 3 s horizon and keeping the one with the most progress that
stays clear of every hypothesis of every nearby agent (an "s-t" check on the route):

- each candidate ramps from the last command to a target acceleration at the jerk limit,
  then holds it; speed stays in ``[0, cap]`` (the cap slows the ego down at the comfortable
  rate ahead of a lower cap); an extra candidate brakes at the emergency rate at once;
- an agent hypothesis is a trajectory at 0 ... 3 s (2 Hz, interpolated to the 0.1 s plan
  grid), projected onto the route: it blocks the ego where it is within the route corridor
  laterally and its along-route extent, grown by a margin, overlaps the ego's footprint;
- a stop wall (a red or stoppable yellow signal) must not be crossed by the front bumper,
  and the ego must still be able to stop comfortably before it at the end of the horizon;
  the wall stands ``stop_margin_m`` before the stop line, or, for an ego creeping at the line
  that can no longer stop that early, where a comfortable stop ends, while that is still
  before the line (:meth:`SpeedPlanner._hold_wall`);
- with the crossing rules, before that point of no return the ego also waits for a gap over
  the whole crossing and for room past the exit (:mod:`sim.planning.crossing`), and, knowing
  its signal's remaining green and amber (SPaT, ``PlannerConfig.spat``), for a green long
  enough to get its rear out of the junction ``spat_margin_s`` before the red;
- no feasible candidate: brake at the emergency rate ("emergency").

Nominal: each predicted agent's most probable maneuver (ensemble mean of probabilities),
its ensemble-mean trajectory; agents without a prediction move at constant velocity.

Fallback (cautious, not frozen): the same primary hypotheses with margins grown by the
spread of the members' positions (capped) and a longer time headway; every (member,
maneuver) with probability above ``prob_eps`` of a leader in the ego's lane; a lower speed
cap inside the junction (the ego creeps through it); and the yielding rule of
:mod:`sim.planning.yielding`: the ego keeps out of a conflict zone while any hypothesis of any other
agent (every member, every likely maneuver) claims it, with a time buffer, and enters as soon
as it is clear; past the stop line it is committed and clears the junction. Alternative
hypotheses of agents outside the ego's lane act only through the zones: a turn hypothesis of
a car in the next lane, 40 m before the junction, sweeps across the ego's lane and would
otherwise stop the ego behind every car it drives beside. Margins grow along the route; across
it they count only up to ``max_lateral_margin_m`` (the next lane is ~1.4 m away).

Values (metres, seconds, m/s, m/s^2, m/s^3) are in :class:`PlannerConfig`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from predictors.base import Prediction
from sim.geometry.route import Route, RouteCache
from sim.planning.agent_check import agent_ok
from sim.planning.config import PlannerConfig
from sim.planning.crossing import GapConfig, check_gap, go_times
from sim.planning.hypotheses import Hypotheses, build_hypotheses
from sim.planning.profiles import speed_profiles
from sim.planning.signal_holds import held_at_red
from sim.planning.yielding import zone_claims, zone_ok
from sim.types import GateDecision, RoadMap, Snapshot

STOP_SIGNALS = ("r", "u")
"""SUMO signal letters that always mean stop (red, red-yellow); ``y`` stops if it can."""


@dataclass(frozen=True)
class PlanResult:
    """One plan.

    Attributes:
        accel_mps2: commanded longitudinal acceleration for the next step.
        planned_speed_mps: ``(T,)`` speed at ``t = 0, dt, ..., horizon``.
        planned_s_m: ``(T,)`` ego centre arc length along the route.
        planned_xy: ``(T, 2)`` ego centre positions, metres.
        candidate: index into the candidate accelerations; ``len(...)`` is emergency braking,
            -1 when there was nothing to plan (no ego).
        reason: ``"free"``, ``"agent"`` (an agent limited the plan), ``"stop_line"``,
            ``"gap"`` (waiting for a gap over the whole crossing), ``"keep_clear"`` (the
            junction's exit has no room), ``"signal"`` (the green left is too short to
            clear the junction, SPaT), ``"yield"`` (a conflict-zone wall),
            ``"speed_cap"``, ``"emergency"``, ``"hold"`` (standing, nothing feasible) or
            ``"no_ego"``.
    """

    accel_mps2: float
    planned_speed_mps: np.ndarray
    planned_s_m: np.ndarray
    planned_xy: np.ndarray
    candidate: int
    reason: str


@runtime_checkable
class Planner(Protocol):
    """Turns what the ego observes (and predicts) into an acceleration."""

    name: str

    def reset(self) -> None:
        """Forget the previous command (new episode)."""
        ...

    def plan(
        self,
        observed: Snapshot,
        road_map: RoadMap,
        prediction: Prediction | None,
        gate: GateDecision,
    ) -> PlanResult: ...


class SpeedPlanner:
    """The shared machinery; ``conservative`` selects the fallback behaviour."""

    def __init__(self, config: PlannerConfig | None = None, *, conservative: bool = False) -> None:
        self.config = config or PlannerConfig()
        self.conservative = conservative
        self.name = "fallback" if conservative else "nominal"
        c = self.config
        self.times = np.arange(round(c.horizon_s / c.dt_s) + 1) * c.dt_s  # (T,)
        self.accels = np.array([*c.candidate_accels_mps2, -c.emergency_decel_mps2])  # (C,)
        self._routes = RouteCache()
        self._last_accel = 0.0
        # the fallback crosses at its junction speed cap, with a longer buffer
        self.gap = GapConfig(
            horizon_s=c.gap_horizon_s,
            accel_mps2=c.gap_accel_mps2,
            speed_mps=c.junction_speed_mps if conservative else c.target_speed_mps,
            buffer_s=c.fallback_gap_buffer_s if conservative else c.gap_buffer_s,
            lat_margin_m=c.lat_margin_m,
            max_lateral_margin_m=c.max_lateral_margin_m,
        )

    def reset(self) -> None:
        self._last_accel = 0.0

    # -- profiles -------------------------------------------------------------------
    def profiles(
        self, s0: float, v0: float, caps: list[tuple[float, float, float]], half_len: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Speed and centre arc length ``(C, T)`` of every candidate
        (:func:`sim.planning.profiles.speed_profiles`).

        ``caps``: ``(s_start, s_end, cap_mps)`` speed caps on stretches of the route
        (front bumper inside the stretch), on top of the cruise cap.
        """
        return speed_profiles(
            self.config, self.accels, self.times.size, self._last_accel, s0, v0, caps, half_len
        )

    # -- constraints ----------------------------------------------------------------
    def _wall_ok(
        self, s: np.ndarray, v: np.ndarray, wall_front_s: float, half_len: float
    ) -> np.ndarray:
        """``(C,)`` True where the front bumper stays before the wall and can still stop."""
        front = s + half_len
        stop_dist = v[:, -1] ** 2 / (2.0 * self.config.comfort_decel_mps2)
        before = np.all(front <= wall_front_s + 1e-6, axis=1)
        return before & (front[:, -1] + stop_dist <= wall_front_s + 0.05)

    def _can_stop_before(self, front0: float, v0: float, wall: float) -> bool:
        """A comfortable stop (after the jerk-limited ramp to full braking) fits."""
        return front0 + self._stop_distance(v0) <= wall

    def _stop_distance(self, v0: float) -> float:
        """Metres a comfortable stop from ``v0`` (m/s) takes, the jerk-limited ramp to full
        comfortable braking included."""
        c = self.config
        ramp_s = c.comfort_decel_mps2 / c.jerk_max_mps3
        return v0 * ramp_s + v0**2 / (2.0 * c.comfort_decel_mps2)

    def _hold_wall(self, front0: float, v0: float, line: float) -> float | None:
        """Where the front bumper (at ``front0``, moving at ``v0``) is held before ``line``
        (metres): ``stop_margin_m`` before it when a comfortable stop fits there; else, for
        an ego creeping at the line, where a comfortable stop from now ends, if that is still
        before the line (it has not entered yet: the check of an entry must not lapse
        because it crept 0.2 m past the margin; seed 37 entered so at the end of its green);
        ``None`` past this point of no return."""
        wall = line - self.config.stop_margin_m
        reach = front0 + self._stop_distance(v0)
        if reach <= wall:
            return wall
        return reach if reach <= line else None

    def _green_too_short(
        self, observed: Snapshot, s0: float, v0: float, half_len: float, j_hi: float
    ) -> bool:
        """SPaT: the ego's signal stops it (``Snapshot.ego_signal_red_in_s``) before its
        go profile (the gap check's: ``gap_accel_mps2`` up to its crossing speed) gets its
        rear past the junction's end ``j_hi`` with ``spat_margin_s`` to spare. False
        without a known remaining time or with ``spat`` off."""
        red_in = float(observed.ego_signal_red_in_s)
        if not self.config.spat or not math.isfinite(red_in) or not math.isfinite(j_hi):
            return False
        g = self.gap
        t_out = go_times(s0, v0, np.array([j_hi + half_len]), g.accel_mps2, g.speed_mps)[0]
        return bool(t_out + self.config.spat_margin_s > red_in)

    def _held_at_red(self, observed: Snapshot, road_map: RoadMap, hyp: Hypotheses) -> np.ndarray:
        """Ids of the agents of ``hyp`` their red light holds
        (:func:`sim.planning.signal_holds.held_at_red`, at ``comfort_decel_mps2``); none
        without SPaT (``spat``), whose entry rule is what makes the assumption hold."""
        if not self.config.spat or hyp.count == 0 or not observed.signal_xy.shape[0]:
            return np.zeros(0, np.int64)
        ids = np.unique(hyp.agent_id)
        mask = held_at_red(observed, ids, road_map.junction_center, self.config.comfort_decel_mps2)
        return ids[mask]

    def _agent_ok(
        self,
        s: np.ndarray,
        v: np.ndarray,
        hyp: Hypotheses,
        route: Route,
        ego_size: np.ndarray,
        cautious: bool,
    ) -> np.ndarray:
        """``(C,)`` :func:`sim.planning.agent_check.agent_ok` on this planner's grid."""
        return agent_ok(self.config, self.times, s, v, hyp, route, ego_size, cautious)

    def _yield_ok(
        self,
        s: np.ndarray,
        v: np.ndarray,
        road_map: RoadMap,
        hyp: Hypotheses,
        route: Route,
        front0: float,
        v0: float,
        half_len: float,
        half_wid: float,
    ) -> np.ndarray | None:
        """``(C,)`` the fallback's yielding rule (:mod:`sim.planning.yielding`); ``None``: no zone
        to check. It applies before the stop line only: past it the ego is in the junction and
        clears it (standing in the crossing traffic is worse), guarded by the agent check."""
        c = self.config
        zones = road_map.conflict_zones
        entries = [z.ego_s_m - z.radius_m - c.stop_margin_m for z in zones]
        checked = np.array(
            [front0 < e and self._can_stop_before(front0, v0, e) for e in entries], dtype=bool
        )
        if not checked.any():
            return None
        stop_s = float(road_map.ego_stop_s_m)
        entry_s = (
            stop_s
            if np.isfinite(stop_s)
            else self._routes.junction_span(road_map, c.junction_radius_m)[0]
        )
        if front0 > entry_s:
            return None  # in the junction: committed, clear it (the agent check still guards)
        claims = zone_claims(zones, hyp, route, self.times, half_wid, c, c.zone_buffer_s)
        return zone_ok(s, v, zones, claims, half_len, checked, c)

    def _entry_line(self, road_map: RoadMap) -> float | None:
        """Arc length where the ego enters the junction for gap acceptance (its stop line,
        else the first zone's start), metres; ``None`` without conflict zones."""
        if not road_map.conflict_zones:
            return None
        line = float(road_map.ego_stop_s_m)
        if not np.isfinite(line):
            line = self._routes.junction_span(road_map, self.config.junction_radius_m)[0]
        return line

    # -- the plan -------------------------------------------------------------------
    def plan(
        self,
        observed: Snapshot,
        road_map: RoadMap,
        prediction: Prediction | None,
        gate: GateDecision,
    ) -> PlanResult:
        c = self.config
        if not observed.has_ego or road_map.ego_route.shape[0] < 2:
            z = np.zeros(self.times.size)
            return PlanResult(0.0, z, z, np.zeros((self.times.size, 2)), -1, "no_ego")
        route = self._routes.get(road_map)
        e = observed.ego
        ego_size = observed.size[e]
        half_len = 0.5 * float(ego_size[0])
        s0 = float(route.project(observed.xy[e])[0])
        v0 = float(observed.speed[e])
        front0 = s0 + half_len

        # the gap wall stands before the entry line while the ego can still stop there
        # comfortably; past that point of no return, and until its rear is out of the
        # junction, the ego is clearing it
        rules = c.crossing_rules
        line = self._entry_line(road_map)
        j_lo, j_hi = self._routes.junction_span(road_map, c.junction_radius_m)
        entry = None
        if line is not None and front0 < line:
            entry = self._hold_wall(front0, v0, line)
        clearing = line is not None and entry is None and s0 - half_len < j_hi
        inside = line is not None and front0 >= line and s0 - half_len < j_hi
        caps = [(-np.inf, np.inf, float(road_map.speed_limit_mps))]
        if self.conservative:
            # the creep speed in the junction; inside it never slower than now (braking in
            # the junction would leave the ego in the crossing traffic)
            cap = max(c.junction_speed_mps, v0) if rules and inside else c.junction_speed_mps
            caps.append((j_lo, j_hi, cap))
        v, s = self.profiles(s0, v0, caps, half_len)

        # only the stretch the ego can reach matters: project onto that window (cheaper)
        reach = max(c.target_speed_mps, v0) * c.horizon_s + 30.0
        win = route.window(s0 - 15.0, s0 + reach)
        # in the junction (front past the stop line, centre not yet out) the ego has the
        # right of way over vehicles standing and waiting for it (sim.planning.hypotheses)
        committed = front0 > float(road_map.ego_stop_s_m) and s0 < j_hi
        hyp = build_hypotheses(
            observed,
            prediction,
            conservative=self.conservative,
            config=c,
            route=win,
            ego_s=s0,
            committed=committed,
            reach_s=c.gap_horizon_s if rules and entry is not None else None,
        )
        feasible = np.ones(self.accels.size, dtype=bool)
        limits: list[tuple[str, np.ndarray]] = []

        walls: list[tuple[str, float]] = []
        sig = observed.ego_signal
        stop_line = float(road_map.ego_stop_s_m)
        if np.isfinite(stop_line) and front0 < stop_line + 0.5:
            hold = self._hold_wall(front0, v0, stop_line) if front0 < stop_line else None
            if sig in STOP_SIGNALS:
                walls.append(("stop_line", stop_line - c.stop_margin_m if hold is None else hold))
            elif sig == "y" and hold is not None:
                walls.append(("stop_line", hold))
        if rules and entry is not None:  # not yet in: enter only when the crossing is clear
            if sig not in STOP_SIGNALS and self._green_too_short(observed, s0, v0, half_len, j_hi):
                walls.append(("signal", entry))
            held = self._held_at_red(observed, road_map, hyp)
            gap = check_gap(observed, win, road_map.conflict_zones, hyp, s0, self.gap, held)
            if not gap.clear:
                walls.append((gap.reason, entry))
        for reason, wall in walls:
            ok = self._wall_ok(s, v, wall, half_len)
            limits.append((reason, ok))
            feasible &= ok
        st_hyp = hyp
        if self.conservative:
            half_wid = 0.5 * float(ego_size[1])
            ok = self._yield_ok(s, v, road_map, hyp, win, front0, v0, half_len, half_wid)
            if ok is not None:
                limits.append(("yield", ok))
                feasible &= ok
            if hyp.count and hyp.primary is not None and hyp.in_lane is not None:
                st_hyp = hyp.subset(hyp.primary | hyp.in_lane)
        # the minimal-risk rule: while clearing the junction the fallback checks agents as the
        # nominal planner does, so it stops inside only where the nominal plan would (a
        # collision otherwise unavoidable), never for its wider margins alone
        cautious = self.conservative and not (rules and clearing)
        ok = self._agent_ok(s, v, st_hyp, win, ego_size, cautious)
        limits.append(("agent", ok))
        feasible &= ok
        feasible[-1] = False  # emergency braking only when nothing else works

        if feasible.any():
            progress = np.where(feasible, s[:, -1], -np.inf)
            k = int(np.argmax(progress))
            reason = "free"
            better = np.arange(self.accels.size) < k
            for name, ok_l in limits:
                if np.any(better & ~ok_l):
                    reason = name
                    break
            if reason == "free" and self.accels[k] < c.candidate_accels_mps2[0] and v0 > 0.1:
                reason = "speed_cap"
        elif v0 < 0.1:
            k, reason = self.accels.size - 1, "hold"  # standing: stay put until it clears
        else:
            k, reason = self.accels.size - 1, "emergency"
        accel = float((v[k, 1] - v[k, 0]) / c.dt_s)
        self._last_accel = accel
        xy, _ = route.point_at(s[k])
        return PlanResult(accel, v[k].copy(), s[k].copy(), xy, k, reason)


def nominal_planner(config: PlannerConfig | None = None) -> SpeedPlanner:
    return SpeedPlanner(config, conservative=False)


def fallback_planner(config: PlannerConfig | None = None) -> SpeedPlanner:
    return SpeedPlanner(config, conservative=True)
