"""Per-episode safety and efficiency metrics, on ground truth.

:class:`EpisodeMetrics` is fed every ground-truth snapshot and reads the episode's
:class:`~sim.types.DecisionLog` (the loop's); :meth:`EpisodeMetrics.finish` computes (names
as in the returned dict):

- ``collision`` (bool), ``collision_time_s``, ``collision_with`` (the other party's kind,
  ``""`` when none); ``collision_ego_speed_mps``: the ego's ground-truth speed at the step of
  first contact (NaN when none) and ``collision_ego_stationary``: that speed is below
  ``stationary_mps`` (0.5 m/s), i.e. the ego was hit while (nearly) stopped rather than
  driving into the other party (False when no collision);
  ``min_distance_m``: smallest footprint-to-footprint gap to any agent.
- ``min_ttc_s`` (``inf`` when never defined), ``ttc_exposed_s``: time with TTC below
  ``ttc_breach_s`` (1.5 s), ``ttc_breach`` (bool), ``min_pet_s`` at path crossings; TTC and
  PET as SUMO's SSM device defines them (:mod:`sim.metrics.ssm`), against every road user;
  ``min_ttc_t_s``, ``min_ttc_with``, ``min_ttc_geometry``, ... describe its worst moment
  (:mod:`sim.metrics.ttc_context`).
- ``hard_brakes``: onsets of ego deceleration below -4 m/s^2; ``max_jerk_mps3``: largest
  |change of the ego's acceleration| per second.
- ``crossed`` (the ego's front passed the end of the junction: its last conflict zone, or
  ``JUNCTION_RADIUS_M`` from the centre without zones, :func:`junction_exit_s`),
  ``time_to_cross_s`` (from
  the ego's first step, so a delayed insertion does not count; NaN when not crossed),
  ``route_completed`` (crossed, or reached the end of the route, or left the simulation at
  its route's end without a collision).
- ``gate_fallback_fraction``, ``gate_activations`` (nominal -> fallback), ``gate_switches``
  (every change), ``gate_faults`` (steps with a predictor fault).
- ``detection_lead_s``: time from the first alarm (fallback onset by ``alarm``, ``oracle``
  or ``random``) within ``lead_window_s`` before the critical moment (the first collision,
  else the minimum TTC if below 3 s, else the minimum distance) to that moment; NaN if none.
- ``duration_s``: simulated time covered.

While the steps come in, :attr:`EpisodeMetrics.cleared_t_s` says when the ego's front first
passed the junction's end (the step ``crossed`` and ``time_to_cross_s`` are computed from), so
the loop can end an episode once the ego has cleared the junction
(``LoopConfig.end_after_cleared_s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from predictors.base import KINDS
from sim.geometry.route import JUNCTION_RADIUS_M, Route, junction_span
from sim.metrics.ssm import Encounter, Track, encounter
from sim.metrics.ssm_lanes import LaneGraph, LanePath
from sim.metrics.ttc_context import NONE as NO_TTC_CONTEXT
from sim.metrics.ttc_context import min_ttc_context
from sim.types import DecisionLog, RoadMap, Snapshot

ALARM_REASONS = ("alarm", "oracle", "random")
WITHOUT_EGO: dict[str, float | int | bool | str] = {
    **dict(min_distance_m=math.inf, min_ttc_s=math.inf, ttc_exposed_s=0.0, ttc_breach=False),
    **dict(min_pet_s=math.inf, hard_brakes=0, max_jerk_mps3=0.0, crossed=False),
    **dict(time_to_cross_s=math.nan, route_completed=False, detection_lead_s=math.nan),
    **NO_TTC_CONTEXT,
}
"""The metrics of an episode whose ego never appeared (its route or track is missing)."""


def corners(xy: np.ndarray, heading: np.ndarray, size: np.ndarray) -> np.ndarray:
    """``(M, 4, 2)`` footprint corners of boxes ``xy (M, 2)``, ``heading (M,)``, ``size (M, 2)``."""
    c, s = np.cos(heading), np.sin(heading)
    fwd = np.stack([c, s], -1) * (0.5 * size[:, 0:1])
    left = np.stack([-s, c], -1) * (0.5 * size[:, 1:2])
    signs = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=float)
    return xy[:, None] + signs[None, :, 0:1] * fwd[:, None] + signs[None, :, 1:2] * left[:, None]


def _point_segment_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def footprint_gap(box_a: np.ndarray, box_b: np.ndarray) -> np.ndarray:
    """``(M,)`` distance between convex quadrilaterals ``(M, 4, 2)``; 0 where they overlap."""
    gaps = []
    for p, q in ((box_a, box_b), (box_b, box_a)):
        a, b = q, np.roll(q, -1, axis=1)  # (M, 4, 2) edges of q
        d = _point_segment_dist(p[:, :, None], a[:, None], b[:, None])  # (M, 4, 4)
        gaps.append(d.min(axis=(1, 2)))
    gap = np.minimum(*gaps)
    # separating-axis test on the 4 edge normals: no separating axis -> overlap
    overlap = np.ones(box_a.shape[0], dtype=bool)
    for box in (box_a, box_b):
        for k in range(2):
            edge = box[:, k + 1] - box[:, k]
            axis = np.stack([-edge[:, 1], edge[:, 0]], -1)
            pa = np.einsum("mcd,md->mc", box_a, axis)
            pb = np.einsum("mcd,md->mc", box_b, axis)
            overlap &= (pa.max(1) >= pb.min(1)) & (pb.max(1) >= pa.min(1))
    return np.where(overlap, 0.0, gap)


def step_min_gaps(steps: list[_Step]) -> tuple[list[float], list[float]]:
    """Per step with an ego and another agent: its time (s) and the smallest footprint gap
    (m) of any agent to the ego (:func:`footprint_gap`), as a per-step loop over every
    agent computes it, bit for bit, at a fraction of its numpy calls.

    Every step's pairs go through one call, and only the pairs that can hold their step's
    minimum: a gap is at most the distance of the two centres and at least that distance
    less both half diagonals, so a pair whose lower bound exceeds its step's smallest centre
    distance (plus 1 mm for rounding) cannot be the minimum. Each pair's gap depends on
    that pair alone (the same operations row by row), so leaving pairs out changes nothing.
    """
    kept = [st for st in steps if st.ego_row >= 0 and st.ids.size >= 2]
    if not kept:
        return [], []
    ego_rows, other_rows, counts = [], [], []
    start = 0
    for st in kept:
        n = st.ids.size
        ego_rows.append(np.full(n - 1, start + st.ego_row))
        other_rows.append(start + np.flatnonzero(np.arange(n) != st.ego_row))
        counts.append(n - 1)
        start += n
    xy = np.concatenate([st.xy for st in kept])
    heading = np.concatenate([st.heading for st in kept])
    size = np.concatenate([st.size for st in kept])
    ego, other = np.concatenate(ego_rows), np.concatenate(other_rows)
    firsts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    centre = np.hypot(*(xy[other] - xy[ego]).T)  # (M,) an upper bound of each gap
    reach = 0.5 * np.hypot(size[:, 0], size[:, 1])  # half diagonals
    bound = np.repeat(np.minimum.reduceat(centre, firsts), counts) + 1e-3
    # NaN positions stay in (their gap decides, as in the loop over every pair)
    pair = ~(centre - reach[ego] - reach[other] > bound)  # at least one per step
    ego, other = ego[pair], other[pair]
    g = footprint_gap(
        corners(xy[ego], heading[ego], size[ego]), corners(xy[other], heading[other], size[other])
    )
    step_of_pair = np.repeat(np.arange(len(kept)), counts)[pair]
    firsts = np.flatnonzero(np.r_[True, step_of_pair[1:] != step_of_pair[:-1]])
    return [st.t for st in kept], np.minimum.reduceat(g, firsts).tolist()


def junction_exit_s(route: Route, road_map: RoadMap) -> float:
    """Arc length along ``route`` (m) the ego's front must pass to have crossed the
    junction: the end of its last conflict zone, or of the stretch within
    ``JUNCTION_RADIUS_M`` of the centre without zones, else the route's end."""
    _, j_hi = junction_span(route, road_map, JUNCTION_RADIUS_M)
    return float(j_hi) if np.isfinite(j_hi) else route.length_m


@dataclass
class _Step:
    t: float
    ids: np.ndarray
    kind: np.ndarray
    xy: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    size: np.ndarray
    ego_row: int
    lane_of: object = None  # Snapshot.lane_of (id -> (lane, position)), None without lanes
    maneuver: np.ndarray | None = None


class EpisodeMetrics:
    """Collects one episode's ground truth and gate decisions; :meth:`finish` -> metrics."""

    def __init__(
        self,
        road_map: RoadMap,
        dt_s: float,
        decisions: DecisionLog | None = None,
        *,
        ttc_breach_s: float = 1.5,
        hard_brake_mps2: float = -4.0,
        lead_window_s: float = 10.0,
        stationary_mps: float = 0.5,
    ) -> None:
        self.road_map = road_map
        self.dt_s = dt_s
        self.ttc_breach_s = ttc_breach_s
        self.hard_brake_mps2 = hard_brake_mps2
        self.lead_window_s = lead_window_s
        self.stationary_mps = stationary_mps
        self.route = Route(road_map.ego_route) if road_map.ego_route.shape[0] >= 2 else None
        self.lane_graph = LaneGraph.of(road_map)  # SUMO-style SSM geometry where lanes exist
        self.steps: list[_Step] = []
        # the episode's decision log, read at finish(); the loop passes (and fills) its own
        self.decisions = decisions if decisions is not None else DecisionLog()
        self.ego_id = -1
        self.collision: tuple[float, str] | None = None
        self.collision_ego_speed = math.nan
        self.encounters: list[Encounter] = []
        self._tracks: dict[int, Track] | None = None  # built once per set of steps
        self._exit_s = junction_exit_s(self.route, road_map) if self.route else math.inf
        self.cleared_t_s: float | None = None
        """Time (s) of the first step at which the ego's front had passed the junction's end
        (:func:`junction_exit_s`); ``None`` until then."""

    def update(self, truth: Snapshot) -> None:
        """Add one ground-truth step (the decisions are read from :attr:`decisions`)."""
        self._tracks = None
        if truth.has_ego and self.ego_id < 0:
            self.ego_id = truth.ego_id
        self.steps.append(
            _Step(
                truth.t_s,
                truth.ids,
                truth.kind,
                truth.xy,
                truth.heading,
                truth.speed,
                truth.accel,
                truth.size,
                truth.ego,
                truth.lane_of,
                truth.route_maneuver,
            )
        )
        if self.cleared_t_s is None and self.route is not None and truth.has_ego:
            e = truth.ego
            s, _, _ = self.route.project(truth.xy[e])
            if float(s) + 0.5 * float(truth.size[e, 0]) >= self._exit_s:
                self.cleared_t_s = float(truth.t_s)
        if self.collision is None and self.ego_id >= 0:
            for col in truth.collisions:
                if col.involves(self.ego_id):
                    other = col.victim_kind if col.collider == self.ego_id else col.collider_kind
                    self.collision = (truth.t_s, other)
                    if truth.has_ego:
                        self.collision_ego_speed = float(truth.speed[truth.ego])
                    break

    # -- tracks -----------------------------------------------------------------------
    def tracks(self) -> dict[int, Track]:
        """Every road user's ground-truth track (the ego's included); built once and shared
        by :meth:`finish` and the online detection (tracks are frozen)."""
        if self._tracks is None:
            self._tracks = self._build_tracks()
        return self._tracks

    def _build_tracks(self) -> dict[int, Track]:
        if not self.steps:
            return {}
        flat = {
            name: np.concatenate([getattr(st, name) for st in self.steps])
            for name in ("ids", "kind", "xy", "heading", "speed", "accel", "size")
        }
        t = np.concatenate([np.full(st.ids.size, st.t) for st in self.steps])
        order = np.lexsort((t, flat["ids"]))  # by id, then time
        ids = flat["ids"][order]
        starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
        ends = np.r_[starts[1:], ids.size]
        paths = self._lane_paths()
        out = {}
        for a, b in zip(starts, ends, strict=True):
            sel = order[a:b]
            size = flat["size"][sel[0]]
            out[int(ids[a])] = Track(
                int(ids[a]),
                int(flat["kind"][sel[0]]),
                t[sel],
                flat["xy"][sel],
                flat["heading"][sel],
                flat["speed"][sel],
                flat["accel"][sel],
                float(size[0]),
                float(size[1]),
            )
        for agent_id, (pt, path, path_s) in paths.items():
            tr = out.get(agent_id)
            if tr is None:
                continue
            rows = {t: k for k, t in enumerate(pt)}
            idx = [rows.get(t) for t in tr.t.tolist()]
            out[agent_id] = replace(
                tr,
                path=tuple(None if k is None else path[k] for k in idx),
                path_s=np.array([np.nan if k is None else path_s[k] for k in idx]),
            )
        return out

    def _lane_paths(self) -> dict[int, tuple[list[float], list, list[float]]]:
        """Per vehicle with lanes: step times, the lane path it follows and its front's arc
        length along it (:meth:`LaneGraph.resolve`); empty without a lane graph."""
        graph = self.lane_graph
        out: dict[int, tuple[list[float], list, list[float]]] = {}
        if graph is None:
            return out
        prev: dict[int, LanePath | None] = {}
        for st in self.steps:
            if not st.lane_of:
                continue
            for row, agent_id in enumerate(st.ids.tolist()):
                got = st.lane_of.get(agent_id)
                if got is None:
                    continue
                lane, pos = got
                m = int(st.maneuver[row]) if st.maneuver is not None else -1
                path = graph.resolve(lane, m, prev.get(agent_id))
                prev[agent_id] = path
                ts, ps, ss = out.setdefault(agent_id, ([], [], []))
                ts.append(st.t)
                ps.append(path)
                ss.append(np.nan if path is None else graph.offset(path, lane) + pos)
        return out

    def finish(self) -> dict[str, float | int | bool | str]:
        """Every metric of the episode (see the module docstring)."""
        t0 = self.steps[0].t if self.steps else 0.0
        t_end = self.steps[-1].t if self.steps else 0.0
        m: dict[str, float | int | bool | str] = {"duration_s": round(t_end - t0 + self.dt_s, 6)}
        tracks = self.tracks()
        ego = tracks.get(self.ego_id)
        m["collision"] = self.collision is not None
        m["collision_time_s"] = self.collision[0] if self.collision else math.nan
        m["collision_with"] = self.collision[1] if self.collision else ""
        v_hit = self.collision_ego_speed if self.collision else math.nan
        m["collision_ego_speed_mps"] = v_hit
        m["collision_ego_stationary"] = bool(self.collision and v_hit < self.stationary_mps)
        m.update(self._gate_metrics())
        if ego is None or self.route is None:
            m.update(WITHOUT_EGO)
            return m

        # distances: every agent row against the ego at the same step
        gaps_t, gaps = step_min_gaps(self.steps)
        m["min_distance_m"] = float(min(gaps)) if gaps else math.inf

        # TTC / PET against every foe (the ego's arc lengths projected once)
        s, _, _ = self.route.project(ego.xy)
        self.encounters = [
            encounter(ego, self.route, tr, graph=self.lane_graph, ego_s=s)
            for a, tr in tracks.items()
            if a != self.ego_id
        ]
        per_step = np.full(ego.t.size, np.inf)
        for enc in self.encounters:
            idx = np.searchsorted(ego.t, enc.t)
            per_step[idx] = np.fmin(per_step[idx], np.where(np.isnan(enc.ttc), np.inf, enc.ttc))
        m["min_ttc_s"] = float(per_step.min()) if per_step.size else math.inf
        m["ttc_exposed_s"] = float(np.sum(per_step < self.ttc_breach_s) * self.dt_s)
        m["ttc_breach"] = bool(m["min_ttc_s"] < self.ttc_breach_s)
        m["min_pet_s"] = min((e.min_pet for e in self.encounters), default=math.inf)
        m.update(min_ttc_context(per_step, ego, self.encounters, tracks, self.decisions))

        # comfort
        acc = ego.accel
        hard = acc < self.hard_brake_mps2
        m["hard_brakes"] = int(np.sum(hard[1:] & ~hard[:-1]) + (1 if hard.size and hard[0] else 0))
        m["max_jerk_mps3"] = (
            float(np.max(np.abs(np.diff(acc))) / self.dt_s) if acc.size > 1 else 0.0
        )

        # progress
        front = s + 0.5 * ego.length_m
        passed = np.flatnonzero(front >= self._exit_s)
        m["crossed"] = bool(passed.size)
        m["time_to_cross_s"] = float(ego.t[passed[0]] - ego.t[0]) if passed.size else math.nan
        left_early = ego.t[-1] < t_end - 1e-6 and self.collision is None
        reached_end = front.max() >= self.route.length_m - 10.0
        m["route_completed"] = bool(m["crossed"] or reached_end or left_early)
        m["detection_lead_s"] = self._lead_time(per_step, ego.t, gaps_t, gaps)
        return m

    def _gate_metrics(self) -> dict[str, float | int]:
        fb = self.decisions.fallback()
        if fb.size == 0:
            return dict(
                gate_fallback_fraction=0.0, gate_activations=0, gate_switches=0, gate_faults=0
            )
        change = np.diff(fb.astype(int))
        return dict(
            gate_fallback_fraction=float(fb.mean()),
            gate_activations=int(np.sum(change == 1) + int(fb[0])),
            gate_switches=int(np.sum(change != 0)),
            gate_faults=int(sum(r == "fault" for r in self.decisions.reasons())),
        )

    def _lead_time(self, ttc: np.ndarray, ttc_t: np.ndarray, gaps_t: list, gaps: list) -> float:
        if self.collision is not None:
            t_crit = self.collision[0]
        elif ttc.size and ttc.min() < 3.0:
            t_crit = float(ttc_t[int(np.argmin(ttc))])
        elif gaps:
            t_crit = float(gaps_t[int(np.argmin(gaps))])
        else:
            return math.nan
        prev = False
        for t, d in self.decisions:
            onset = d.fallback and not prev and d.reason in ALARM_REASONS
            prev = d.fallback
            if onset and t_crit - self.lead_window_s <= t <= t_crit + 1e-9:
                return float(t_crit - t)
        return math.nan


def kind_name(kind: int) -> str:
    return KINDS[kind] if 0 <= kind < len(KINDS) else "unknown"
