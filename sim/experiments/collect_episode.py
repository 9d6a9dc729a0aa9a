"""One episode of ``predguard collect``: the closed loop, stepped, with a window cutter that
cuts it into scene windows (:func:`collect_windows`).

Per window (every ``stride_s`` from the first time a full 6-frame history exists, while 3 s of
ground truth remain): every agent present in the *observed* snapshot, its observed 2 Hz
history, and from the *ground truth* at the window's true time its future, its label
(:func:`sim.metrics.maneuver_labels.label_maneuvers`) and its route maneuver. ``t_s`` is the
true time; with sensing latency the last history frame is ``latency_steps`` steps older. The ego
(when present) is part of the scene but never a target: its motion is the controller's.

*Observed* is what the loop's prediction stage sees. With ``tracking`` (the default, as in
``run``) that is the tracker's snapshot: rows are tracks (ids from
:data:`~sim.perception.tracker.TRACK_ID_BASE`), histories their filtered states, and the future,
label and route maneuver are those of the world agent the track followed (the tracker's
association, ``StepView.truth_ids``, mapped as the loop's online detection and
``calibrate-gate`` map it: :func:`sim.loop.prediction_stage.truth_ids_for`). A track whose world
agent is absent from the truth at the window's time is not a target; when several tracks follow
one world agent, only the one with the most valid history frames is. Without tracking, rows are
the raw detections under their world ids (the collection before 2026-12-17).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from predictors.base import FRAME_DT_S, KINDS, MANEUVERS, TF, TH, PredictionInput
from predictors.data.dataset import SceneWindows
from sim.errors import SimError
from sim.loop.closed_loop import ClosedLoop
from sim.loop.config import LoopConfig
from sim.loop.prediction_stage import truth_ids_for
from sim.metrics.maneuver_labels import STOP, label_maneuvers
from sim.perception.history import HistoryBuffer
from sim.planning.speed_keeper import SpeedKeeper
from sim.types import KIND_INDEX, RoadMap, Snapshot
from sim.worlds.base import World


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


class WindowCutter:
    """Cuts ``collect``'s windows from the loop's steps: keeps the ground truth and the
    observed 2 Hz history, and marks a window every ``stride_s``. A
    :class:`~sim.loop.step_view.StepSink` for raw detections (the observed ids are world ids);
    with the tracker, :meth:`step` needs each step's ``truth_ids``.

    Args:
        stride_s: seconds between windows, a positive multiple of the episode step.

    Raises:
        SimError: (at :meth:`begin`) a stride that is not a multiple of the step.
    """

    def __init__(self, stride_s: float) -> None:
        self.stride_s = float(stride_s)
        self.track = _Track(steps={})
        # (true step, window, ego id, world id behind each of the window's rows)
        self.cuts: list[tuple[int, PredictionInput, int, np.ndarray]] = []
        self.road_map: RoadMap | None = None
        self.dt_s = 0.0
        self.last_step = -1
        self._step0: int | None = None

    def begin(self, road_map: RoadMap, dt_s: float) -> None:
        stride = int(round(self.stride_s / dt_s))
        if stride < 1 or abs(stride * dt_s - self.stride_s) > 1e-6:
            raise SimError(
                f"--stride-s must be a positive multiple of the step {dt_s} s, got {self.stride_s}"
            )
        self.road_map, self.dt_s, self._stride = road_map, float(dt_s), stride
        self._fs = int(round(FRAME_DT_S / dt_s))
        self._hist = HistoryBuffer(dt_s)
        self.track, self.cuts, self.last_step, self._step0 = _Track(steps={}), [], -1, None

    def step(
        self, truth: Snapshot, observed: Snapshot, truth_ids: np.ndarray | None = None
    ) -> None:
        """One step: ``truth``, the ``observed`` snapshot the predictor saw, and ``truth_ids
        (N,)``, the world id behind each row of ``observed`` (``None``: its own ids, raw
        detections)."""
        step = int(round(truth.t_s / self.dt_s))
        if self._step0 is None:
            self._step0 = step
        order = np.argsort(truth.ids, kind="stable")
        self.track.steps[step] = (truth.ids[order].astype(np.int64), order, truth)
        self._hist.push(observed)
        k = step - self._step0 - (TH - 1) * self._fs
        if k >= 0 and k % self._stride == 0:
            inp = self._hist.window(observed)
            world = inp.ids if truth_ids is None else truth_ids_for(observed, truth_ids, inp.ids)
            self.cuts.append((step, inp, truth.ego_id, world))
        self.last_step = step

    def windows(self, episode: int) -> tuple[SceneWindows | None, dict]:
        """The episode's windows (``None`` when none has 3 s of ground truth after it) and
        stats: ``agree``/``agree_total`` (labeler vs route on junction-crossing vehicle
        samples), ``steps``."""
        assert self.road_map is not None and self._step0 is not None, "no step was seen"
        fs, dt_s = self._fs, self.dt_s
        cuts = [c for c in self.cuts if c[0] + TF * fs <= self.last_step]
        stats = {"steps": self.last_step - self._step0, "agree": 0, "agree_total": 0}
        if not cuts:
            return None, stats
        center, radius = _junction_radius(self.road_map)
        times = _crossing_times(self.track, center, radius, dt_s)
        parts = [
            _cut(self.track, step, inp, world, ego_id, fs, dt_s, episode, times, stats)
            for step, inp, ego_id, world in cuts
        ]
        return SceneWindows.concatenate(parts), stats


def collect_windows(
    world: World, episode: int, seed: int, stride_s: float = 1.0, tracking: bool = True
) -> tuple[SceneWindows | None, dict]:
    """Roll out one episode of ``world``'s scenario with the data-collection ego driver and
    cut its scene windows.

    The episode is the closed loop (:class:`sim.loop.closed_loop.ClosedLoop`, stepped as
    ``run_episode`` steps it) with the :class:`~sim.planning.speed_keeper.SpeedKeeper` as the
    ego's controller, no predictor, the ``ungated`` policy, and every step's view handed to a
    :class:`WindowCutter`; it runs until the world is done (also after the ego has left). Its
    seeds are the loop's (:mod:`sim.seeding`). ``tracking``: the histories are the tracker's
    tracks, as the loop's predictor sees them (``LoopConfig.tracking``); else raw detections.

    Returns:
        The windows (None when none could be cut) and stats: ``agree``/``agree_total``
        (labeler vs route on junction-crossing vehicle samples), ``steps``, and the ego's
        ``collision`` (bool) from the loop's metrics, ``ego_start`` (where and when the
        ego appeared, :attr:`sim.loop.result.EpisodeResult.ego_start`).

    Raises:
        SimError: a bad stride or a failing world.
    """
    scenario = world.scenario
    cutter = WindowCutter(stride_s)
    driver = SpeedKeeper(scenario.ego.target_speed_mps, scenario.behavior)
    # the collection ego follows its leader as observed: with the tracker, as the tracks
    # show it (as in ``run``), so its motion, a neighbour's context, may differ slightly
    cfg = LoopConfig(stop_when_ego_gone=False, online_detection=False, tracking=tracking)
    loop = ClosedLoop(scenario, seed, "ungated", None, world=world, config=cfg, controller=driver)
    try:
        view = loop.reset()
        cutter.begin(loop.road_map, loop.dt_s)
        cutter.step(view.truth, view.observed, view.truth_ids if tracking else None)
        while not loop.done:
            view = loop.step()
            cutter.step(view.truth, view.observed, view.truth_ids if tracking else None)
    except BaseException:
        loop.close()
        raise
    result = loop.finish()
    windows, stats = cutter.windows(episode)
    stats["collision"] = bool(result.metrics.get("collision", False))
    stats["ego_start"] = result.ego_start
    return windows, stats


def _junction_radius(rm: RoadMap) -> tuple[np.ndarray, float]:
    """Centre and radius (metres) of the junction area: the stop lines' farthest midpoint."""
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


def _cut(
    track: _Track,
    step: int,
    inp: PredictionInput,
    world: np.ndarray,
    ego_id: int,
    fs: int,
    dt_s: float,
    episode: int,
    times: dict,
    stats: dict,
) -> SceneWindows:
    """One scene window: observed history + ground-truth future, labels and route maneuver of
    the world agent behind each row (``world (N,)``: world ids; ``inp.ids`` for raw
    detections, the tracks' associated agents with the tracker)."""
    ids = world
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
    target &= _first_of_each_agent(ids, inp.valid.sum(axis=1))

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
        ids=inp.ids[None],
        agent_mask=np.ones((1, n), dtype=bool),
        future=future[None],
        future_valid=fut_valid[None],
        label=label.astype(np.int8)[None],
        route_maneuver=route.astype(np.int8)[None],
        target=target[None],
        episode=np.array([episode], dtype=np.int32),
        t_s=np.array([t_now], dtype=np.float32),
    )


def _first_of_each_agent(world: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: per world id, the row with the most valid history frames (``frames
    (N,)``; the first such row on a tie). All True when the ids are distinct (raw detections);
    with the tracker, a second track on one agent is not a second sample of its future."""
    order = np.lexsort((np.arange(world.size), -frames, world))  # by id, most frames first
    keep = np.zeros(world.size, dtype=bool)
    first = np.ones(world.size, dtype=bool)
    first[1:] = world[order][1:] != world[order][:-1]
    keep[order[first]] = True
    return keep


def window_counts(w: SceneWindows) -> dict:
    """Target samples per maneuver class and per kind (JSON-able)."""
    t = w.target
    return {
        "num_scenes": w.num_scenes,
        "num_samples": int(t.sum()),
        "per_class": {m: int(np.sum(t & (w.label == i))) for i, m in enumerate(MANEUVERS)},
        "per_kind": {k: int(np.sum(t & (w.kind == i))) for i, k in enumerate(KINDS)},
    }
