"""The scene and prediction layers of a recording: what is drawn in the top-down view.

One :class:`ScenePainter` per recording; it keeps the short history trails and the last
logged signal states. Every method makes one ``rec.log`` call per layer (all agents batched).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import rerun as rr

from predictors.base import MANEUVERS, Prediction
from sim import recording_layers as layers
from sim.state import RoadMap, Snapshot

TRAIL_PERIOD_S = 0.5
"""History trails are sampled at 2 Hz ..."""
TRAIL_POINTS = 7
"""... and keep 3 s (7 samples including the oldest), plus the current position."""


@dataclass(frozen=True)
class Detail:
    """What one detail level records (see the module docstring)."""

    pred_period_s: float
    pred_radius_m: float
    pred_max_agents: int
    min_maneuver_prob: float
    max_maneuvers: int
    trail_every_step: bool
    observed: bool


DETAILS: dict[str, Detail] = {
    "low": Detail(0.5, 40.0, 12, 0.1, 2, trail_every_step=False, observed=False),
    "full": Detail(0.0, math.inf, 1_000_000, 0.0, 4, trail_every_step=True, observed=True),
}


class ColumnBuffer:
    """Per-step values of the every-step entities, sent as columns: one ``send_columns`` call
    per entity per flush instead of one ``log`` call per entity per step.

    Holds scalars (``Scalars``) and batches of same-length line strips (``LineStrips2D``).
    Whatever is buffered is lost only if the process dies without :meth:`flush` (SIGKILL);
    the recorder flushes on close, on exceptions, on Ctrl-C and at exit.
    """

    def __init__(self, timeline: str) -> None:
        self.timeline = timeline
        self._scalars: dict[str, tuple[list[float], list[float]]] = {}
        self._strips: dict[str, tuple[list[float], list[np.ndarray]]] = {}

    def scalar(self, entity: str, t_s: float, value: float) -> None:
        times, values = self._scalars.setdefault(entity, ([], []))
        times.append(t_s)
        values.append(value)

    def strips(self, entity: str, t_s: float, strips: np.ndarray) -> None:
        """``strips``: ``(n, P, 2)`` with the same P at every step of ``entity``."""
        times, batches = self._strips.setdefault(entity, ([], []))
        times.append(t_s)
        batches.append(np.asarray(strips, dtype=np.float32))

    def flush(self, rec: rr.RecordingStream) -> None:
        for entity, (times, values) in self._scalars.items():
            if times:
                rec.send_columns(
                    entity,
                    indexes=[rr.TimeColumn(self.timeline, duration=np.asarray(times))],
                    columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)),
                )
        for entity, (times, batches) in self._strips.items():
            if times:
                lengths = [b.shape[0] for b in batches]
                columns = rr.LineStrips2D.columns(strips=np.concatenate(batches, axis=0))
                rec.send_columns(
                    entity,
                    indexes=[rr.TimeColumn(self.timeline, duration=np.asarray(times))],
                    columns=columns.partition(lengths),
                )
        self._scalars.clear()
        self._strips.clear()


class ScenePainter:
    """Logs the static road and, per step, the agents and the predictions (see ``DETAILS``)."""

    def __init__(self, rec: rr.RecordingStream, detail: Detail, columns: ColumnBuffer) -> None:
        self.rec = rec
        self.detail = detail
        self.columns = columns
        self._trail_ids = np.zeros(0, dtype=np.int64)  # (M,) agents of the trail buffer
        self._trail_xy = np.zeros((0, TRAIL_POINTS, 2), dtype=np.float32)  # (M, P, 2)
        self._last_trail_t = -math.inf
        self._last_signal: np.ndarray | None = None
        self._styled = False
        self._agent_key: tuple[bytes, bytes] | None = None  # ids and kinds whose labels are logged

    def log_map(self, road_map: RoadMap) -> None:
        """Lanes, crossings, stop lines, conflict zones, ego route and junction ring (static)."""
        rec = self.rec
        grey = [110, 110, 110, 255]
        rec.log(
            "map/lanes", rr.LineStrips2D(list(road_map.lanes), colors=grey, radii=0.15), static=True
        )
        if road_map.crossings:
            rec.log(
                "map/crossings",
                rr.LineStrips2D(list(road_map.crossings), colors=[220, 220, 220, 160], radii=1.0),
                static=True,
            )
        if len(road_map.stop_lines):
            rec.log(
                "map/stop_lines",
                rr.LineStrips2D(road_map.stop_lines, colors=[255, 255, 255], radii=0.25),
                static=True,
            )
        if road_map.conflict_zones:
            zones = [layers.circle(z.center, z.radius_m) for z in road_map.conflict_zones]
            labels = [z.movement or f"s={z.ego_s_m:.0f} m" for z in road_map.conflict_zones]
            rec.log(
                "map/conflict_zones",
                rr.LineStrips2D(zones, colors=[255, 80, 200, 200], labels=labels),
                static=True,
            )
        if len(road_map.ego_route):
            rec.log(
                "map/ego_route",
                rr.LineStrips2D([road_map.ego_route], colors=[255, 60, 60, 110], radii=0.6),
                static=True,
            )
        ring = layers.circle(road_map.junction_center, road_map.radius_m, segments=64)
        rec.log(
            "map/junction",
            rr.LineStrips2D([ring], colors=[90, 90, 90, 120], radii=0.1),
            static=True,
        )

    def log_scene(self, truth: Snapshot, observed: Snapshot | None, relevant_id: int) -> None:
        """Agents (oriented outlines), ego, trails, signal heads, relevant ring, observed xy."""
        rec, t = self.rec, float(truth.t_s)
        outline = layers.footprints(truth.xy, truth.heading, truth.size)
        colors = layers.kind_colors(truth.kind)
        others = np.ones(truth.num_agents, dtype=bool)
        if truth.has_ego:
            others[truth.ego] = False
            if not self._styled:  # styles of the one-strip layers, once (static)
                self._styled = True
                style = rr.LineStrips2D.from_fields(
                    colors=layers.EGO_COLOR, radii=0.2, labels="ego"
                )
                rec.log("world/ego", style, static=True)
                ring_style = rr.LineStrips2D.from_fields(colors=[255, 255, 0, 255], radii=0.15)
                rec.log("world/relevant", ring_style, static=True)
            self.columns.strips("world/ego", t, outline[truth.ego : truth.ego + 1])
        # Labels and colours only when the set of agents changes (latest-at keeps them).
        key = (truth.ids[others].tobytes(), truth.kind[others].tobytes())
        if key != self._agent_key:
            self._agent_key = key
            labels = [str(i) for i in truth.ids[others]]
            rec.log(
                "world/agents", rr.LineStrips2D.from_fields(colors=colors[others], labels=labels)
            )
        self.columns.strips("world/agents", t, outline[others])
        sample = t - self._last_trail_t >= TRAIL_PERIOD_S - 1e-9
        if sample:
            self._last_trail_t = t
            self._push_trails(truth)
        if sample or self.detail.trail_every_step:
            self._log_trails(truth)
        if truth.signal_state.shape[0] and (
            self._last_signal is None or not np.array_equal(self._last_signal, truth.signal_state)
        ):
            self._last_signal = truth.signal_state.copy()
            sig_colors = [
                layers.SIGNAL_COLORS.get(str(s), (200, 200, 200, 255)) for s in truth.signal_state
            ]
            rec.log("world/signals", rr.Points2D(truth.signal_xy, colors=sig_colors, radii=0.8))
        row = truth.index_of(relevant_id) if relevant_id >= 0 else -1
        radius = 0.6 * float(truth.size[row, 0]) + 1.0
        ring = layers.circle(truth.xy[row], radius, segments=16)[None]  # (1, 17, 2)
        self.columns.strips("world/relevant", t, ring if row >= 0 else ring[:0])
        if self.detail.observed and observed is not None:
            rec.log(
                "world/observed", rr.Points2D(observed.xy, colors=[255, 255, 255, 200], radii=0.3)
            )

    def _push_trails(self, truth: Snapshot) -> None:
        """Shift every agent's trail by one sample; new agents start a trail at their position."""
        now = truth.xy.astype(np.float32)[:, None, :]  # (N, 1, 2)
        old = layers.rows_of(self._trail_ids, truth.ids)  # (N,) row in the old trails or -1
        known = self._trail_xy[np.clip(old, 0, None), 1:] if self._trail_ids.size else None
        fresh = np.repeat(now, TRAIL_POINTS - 1, axis=1)  # (N, P-1, 2)
        past = np.where((old >= 0)[:, None, None], known, fresh) if known is not None else fresh
        self._trail_xy = np.concatenate([past, now], axis=1)  # (N, P, 2), oldest first
        self._trail_ids = truth.ids.copy()

    def _log_trails(self, truth: Snapshot) -> None:
        """One strip per agent: its trail samples plus its current position."""
        rows = layers.rows_of(self._trail_ids, truth.ids)
        has = rows >= 0
        now = truth.xy[has].astype(np.float32)[:, None, :]
        strips = np.concatenate([self._trail_xy[rows[has]], now], axis=1)  # (n, P + 1, 2)
        colors = layers.kind_colors(truth.kind, truth.ego)[has]
        colors[:, 3] = 120
        self.rec.log("world/trails", rr.LineStrips2D(strips, colors=colors, radii=0.1))

    def log_prediction(self, pred: Prediction, scene: Snapshot, relevant_id: int) -> None:
        """Member trajectories per maneuver, ensemble mean, FPE ellipse, relevant agent's probs.

        ``scene`` gives the current positions the trajectories start from (observed, usually).
        """
        rec, d = self.rec, self.detail
        rows = layers.rows_of(scene.ids, pred.ids)
        start = np.where(rows[:, None] >= 0, scene.xy[np.clip(rows, 0, None)], np.nan)  # (N, 2)
        center = scene.xy[scene.ego] if scene.has_ego else None
        keep = layers.select_agents(
            pred.ids,
            start,
            center,
            radius_m=d.pred_radius_m,
            max_agents=d.pred_max_agents,
            always=relevant_id,
        )
        keep = keep[pred.valid[keep] & np.isfinite(pred.traj[:, keep]).all(axis=(0, 2, 3, 4))]
        probs, traj, start, ids = (
            pred.probs[:, keep],
            pred.traj[:, keep],
            start[keep],
            pred.ids[keep],
        )
        mean_probs = probs.mean(axis=0)  # (n, Z)
        # Rank of each maneuver per agent (0 = most likely): draw the top max_maneuvers.
        rank = np.argsort(np.argsort(-mean_probs, axis=-1), axis=-1)  # (n, Z)
        for z, name in enumerate(MANEUVERS):
            drawn = (mean_probs[:, z] >= d.min_maneuver_prob) & (rank[:, z] < d.max_maneuvers)
            strips, colors = layers.member_strips(traj[:, drawn], start[drawn], probs[:, drawn], z)
            rec.log(f"pred/members/{name}", rr.LineStrips2D(strips, colors=colors, radii=0.08))
        best = layers.most_likely(probs) if len(keep) else np.zeros(0, dtype=np.int64)
        means = layers.mean_strips(traj, start, best)
        rec.log(
            "pred/mean",
            rr.LineStrips2D(
                means,
                colors=layers.MANEUVER_COLORS[best],
                radii=0.2,
                labels=layers.probability_labels(ids, mean_probs),
            ),
        )
        ellipses, ok = layers.fpe_ellipses(traj, best, segments=16)
        rec.log(
            "pred/fpe_ellipse",
            rr.LineStrips2D(ellipses[ok], colors=layers.MANEUVER_COLORS[best[ok]], radii=0.1),
        )
        hit = np.flatnonzero(pred.ids == relevant_id)
        if hit.size:
            rec.log("relevant/maneuver_probs", rr.BarChart(pred.probs[:, hit[0]].mean(axis=0)))
