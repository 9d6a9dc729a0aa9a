"""One episode of ``predguard collect``: roll it out and cut it into scene windows.

Per window (every ``stride_s`` from the first time a full 6-frame history exists, while 3 s of
ground truth remain): every agent present in the *observed* snapshot (sensing applied), its
observed 2 Hz history, and from the *ground truth* at the window's true time its future, its
label (:func:`sim.metrics.maneuver_labels.label_maneuvers`) and its route maneuver. ``t_s`` is the
true time; with sensing latency the last history frame is ``latency_steps`` steps older. The ego
(when present) is part of the scene but never a target: its motion is the controller's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from predictors.base import FRAME_DT_S, KINDS, MANEUVERS, TF, TH, PredictionInput
from predictors.data.dataset import SceneWindows
from scenarios.spec import Behavior
from sim.errors import SimError
from sim.metrics.maneuver_labels import STOP, label_maneuvers
from sim.perception.history import HistoryBuffer
from sim.perception.sensing import SensingModel
from sim.types import KIND_INDEX, Snapshot
from sim.worlds.base import World


def sensing_seed(episode_seed: int) -> int:
    """The sensing model's seed of an episode, independent of the world's stream."""
    return int(np.random.SeedSequence([episode_seed, 0x5E45]).generate_state(1)[0])


@dataclass
class _Track:
    """Ground truth of one episode, indexed by step for fast future lookups."""

    steps: dict[int, tuple[np.ndarray, np.ndarray, Snapshot]]  # step -> (sorted ids, order, snap)

    def rows(self, step: int, ids: np.ndarray) -> tuple[Snapshot | None, np.ndarray, np.ndarray]:
        """Rows of ``ids`` in the truth at ``step`` and a hit mask ((N,), (N,))."""
        entry = self.steps.get(step)
        if entry is None or entry[0].size == 0:
            return None, np.zeros(ids.size, dtype=np.int64), np.zeros(ids.size, dtype=bool)
        sorted_ids, order, snap = entry
        pos = np.minimum(np.searchsorted(sorted_ids, ids), sorted_ids.size - 1)
        hit = sorted_ids[pos] == ids
        return snap, order[pos], hit


class SpeedKeeper:
    """A simple ego driver for data collection: IDM towards the target speed along its route.

    It follows the nearest leader within ``lane_half_width_m`` of the route ahead and stops
    at the stop line when its signal is red or yellow (and it can still stop comfortably);
    it is not a planner and ignores crossing traffic.
    """

    def __init__(self, target_speed_mps: float, behavior: Behavior, lane_half_width_m: float = 1.8):
        self.v0 = target_speed_mps
        self.a = behavior.accel_mps2
        self.b = min(behavior.decel_mps2, 3.0)
        self.s0 = max(behavior.min_gap_m, 2.0)
        self.T = max(behavior.tau_s, 1.0)
        self.half_width = lane_half_width_m

    def _route_s(self, route: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arc length along ``route (P,2)`` and lateral distance of points ``xy (M,2)``."""
        a, seg = route[:-1], np.diff(route, axis=0)  # (P-1, 2)
        seg_len = np.maximum(np.linalg.norm(seg, axis=1), 1e-9)
        s_start = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
        rel = xy[:, None, :] - a[None]  # (M, P-1, 2)
        u = np.clip(np.einsum("mpk,pk->mp", rel, seg) / seg_len**2, 0.0, 1.0)
        foot = a[None] + u[..., None] * seg[None]
        dist = np.linalg.norm(xy[:, None, :] - foot, axis=2)  # (M, P-1)
        best = np.argmin(dist, axis=1)
        m = np.arange(xy.shape[0])
        return s_start[best] + u[m, best] * seg_len[best], dist[m, best]

    def accel(self, truth: Snapshot, road_map) -> float:
        """Longitudinal acceleration command, m/s^2."""
        v = float(truth.speed[truth.ego])
        free = self.a * (1.0 - (v / self.v0) ** 4)
        route = np.asarray(road_map.ego_route, dtype=np.float64)
        if route.shape[0] < 2:
            return float(np.clip(free, -self.b, self.a))
        s, d = self._route_s(route, truth.xy)
        s_ego = s[truth.ego]
        ahead = (d < self.half_width) & (s > s_ego) & (np.arange(truth.num_agents) != truth.ego)
        gaps, speeds = list(s[ahead] - s_ego - truth.size[ahead, 0]), list(truth.speed[ahead])
        stop_gap = road_map.ego_stop_s_m - s_ego
        must_stop = truth.ego_signal == "r" or v * v / (2.0 * self.b) < stop_gap
        if truth.ego_signal in ("r", "y", "u") and 0.0 < stop_gap < 80.0 and must_stop:
            gaps.append(stop_gap)
            speeds.append(0.0)
        if not gaps:
            return float(np.clip(free, -self.b, self.a))
        i = int(np.argmin(gaps))
        gap, dv = max(gaps[i], 0.1), v - speeds[i]
        s_star = self.s0 + max(0.0, v * self.T + v * dv / (2.0 * np.sqrt(self.a * self.b)))
        acc = self.a * (1.0 - (v / self.v0) ** 4 - (s_star / gap) ** 2)
        return float(np.clip(acc, -2.0 * self.b, self.a))


def _junction_radius(world: World) -> tuple[np.ndarray, float]:
    """Centre and radius (metres) of the junction area: the stop lines' farthest midpoint."""
    rm = world.road_map
    center = np.asarray(rm.junction_center, dtype=np.float64)
    if rm.stop_lines.size:
        mids = rm.stop_lines.mean(axis=1)
        return center, float(np.max(np.linalg.norm(mids - center, axis=1)))
    return center, 15.0


def _crossing_times(track: _Track, center: np.ndarray, radius: float, dt_s: float) -> dict:
    """Per agent id: (first seen, first inside, last inside, last seen) times, seconds."""
    out: dict[int, list[float]] = {}
    for step in sorted(track.steps):
        _, _, snap = track.steps[step]
        t = step * dt_s
        inside = np.linalg.norm(snap.xy - center, axis=1) <= radius
        for aid, ins in zip(snap.ids.tolist(), inside.tolist(), strict=True):
            rec = out.setdefault(aid, [t, np.inf, -np.inf, t])
            rec[3] = t
            if ins:
                rec[1] = min(rec[1], t)
                rec[2] = t
    return out


def run_episode(
    world: World, episode: int, seed: int, stride_s: float = 1.0
) -> tuple[SceneWindows | None, dict]:
    """Roll out one episode and cut its scene windows.

    Returns:
        The windows (None when none could be cut) and stats: ``agree``/``agree_total``
        (labeler vs route on junction-crossing vehicle samples), ``steps``.
    """
    scenario, dt_s = world.scenario, world.dt_s
    fs = int(round(FRAME_DT_S / dt_s))
    stride = int(round(stride_s / dt_s))
    if stride < 1 or abs(stride * dt_s - stride_s) > 1e-6:
        raise SimError(
            f"--stride-s must be a positive multiple of the step {dt_s} s, got {stride_s}"
        )
    sensing = SensingModel(scenario.sensing, dt_s, seed=sensing_seed(seed))
    hist = HistoryBuffer(dt_s)
    ego_ctl = SpeedKeeper(scenario.ego.target_speed_mps, scenario.behavior)
    track = _Track(steps={})
    cuts: list[tuple[int, PredictionInput, int]] = []  # (true step, observed window, ego id)

    truth = world.reset(seed)
    step0 = int(round(truth.t_s / dt_s))
    while True:
        step = int(round(truth.t_s / dt_s))
        order = np.argsort(truth.ids, kind="stable")
        track.steps[step] = (truth.ids[order].astype(np.int64), order, truth)
        seen = sensing.observe(truth)
        hist.push(seen)
        k = step - step0 - (TH - 1) * fs
        if k >= 0 and k % stride == 0:
            cuts.append((step, hist.window(seen), truth.ego_id))
        if world.done:
            break
        truth = world.step(ego_ctl.accel(truth, world.road_map) if truth.has_ego else None)
    last_step = int(round(truth.t_s / dt_s))
    cuts = [c for c in cuts if c[0] + TF * fs <= last_step]
    stats = {"steps": last_step - step0, "agree": 0, "agree_total": 0}
    if not cuts:
        return None, stats
    center, radius = _junction_radius(world)
    times = _crossing_times(track, center, radius, dt_s)
    parts = [
        _cut(track, step, inp, ego_id, fs, dt_s, episode, times, stats)
        for step, inp, ego_id in cuts
    ]
    return SceneWindows.concatenate(parts), stats


def _cut(
    track: _Track,
    step: int,
    inp: PredictionInput,
    ego_id: int,
    fs: int,
    dt_s: float,
    episode: int,
    times: dict,
    stats: dict,
) -> SceneWindows:
    """One scene window: observed history + ground-truth future, labels and route maneuver."""
    ids = inp.ids
    n = ids.size
    now, rows, present = track.rows(step, ids)
    future = np.zeros((n, TF, 2), dtype=np.float32)
    fut_h = np.zeros((n, TF))
    fut_v = np.zeros((n, TF))
    fut_valid = np.zeros((n, TF), dtype=bool)
    for j in range(TF):
        snap, r, hit = track.rows(step + (j + 1) * fs, ids)
        hit &= present
        if snap is None:
            continue
        future[hit, j] = snap.xy[r[hit]]
        fut_h[hit, j] = snap.heading[r[hit]]
        fut_v[hit, j] = snap.speed[r[hit]]
        fut_valid[:, j] = hit
    heading_now = np.where(present, now.heading[rows], 0.0) if now is not None else np.zeros(n)
    xy_now = np.where(present[:, None], now.xy[rows], 0.0) if now is not None else np.zeros((n, 2))
    label = label_maneuvers(
        heading_now, future, fut_h, fut_v, inp.kind, fut_valid & present[:, None], xy_now
    )
    route = np.full(n, -1, dtype=np.int64)
    if now is not None and now.route_maneuver is not None:
        route[present] = now.route_maneuver[rows[present]]
    target = fut_valid.all(axis=1) & (label >= 0) & (ids != ego_id)

    # labeler vs route: vehicles whose whole junction crossing lies inside the horizon
    t_now = step * dt_s
    pedestrian = KIND_INDEX["pedestrian"]
    horizon = TF * FRAME_DT_S
    for i in np.flatnonzero(target & (route >= 0) & (label != STOP) & (inp.kind != pedestrian)):
        seen_first, t_in, t_out, seen_last = times.get(int(ids[i]), (0, np.inf, -np.inf, 0))
        # entered and left the junction during the episode, both within [now, now + 3 s]
        if seen_first < t_in <= t_out < seen_last and t_now <= t_in and t_out <= t_now + horizon:
            stats["agree_total"] += 1
            stats["agree"] += int(label[i] == route[i])
    return SceneWindows(
        hist=inp.hist[None],
        valid=inp.valid[None],
        kind=inp.kind.astype(np.int8)[None],
        ids=ids[None],
        agent_mask=np.ones((1, n), dtype=bool),
        future=future[None],
        future_valid=fut_valid[None],
        label=label.astype(np.int8)[None],
        route_maneuver=route.astype(np.int8)[None],
        target=target[None],
        episode=np.array([episode], dtype=np.int32),
        t_s=np.array([t_now], dtype=np.float32),
    )


def window_counts(w: SceneWindows) -> dict:
    """Target samples per maneuver class and per kind (JSON-able)."""
    t = w.target
    return {
        "num_scenes": w.num_scenes,
        "num_samples": int(t.sum()),
        "per_class": {m: int(np.sum(t & (w.label == i))) for i, m in enumerate(MANEUVERS)},
        "per_kind": {k: int(np.sum(t & (w.kind == i))) for i, k in enumerate(KINDS)},
    }
