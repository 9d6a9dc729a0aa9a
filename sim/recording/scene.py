"""The scene and prediction layers of a recording: what is drawn in the top-down view.

One :class:`ScenePainter` per recording; it keeps the short history trails and the last
logged signal states. The map is logged at once (static); every per-step layer (all agents
batched in one row) goes to a :class:`~sim.recording.columns.ColumnBuffer` and reaches Rerun
as columns on its flush. Per-entity constants (radii, the ego's colour and label) are logged
once as static styles. The agents and the tracks, with their short labels and the details
behind them, are :mod:`sim.recording.agents`'s; the prediction's layers carry no labels (the
agents' labels name the top mode, the selection panel shows the rest).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr

from predictors.base import MANEUVERS, Prediction
from sim.recording import layers
from sim.recording.agents import AgentPainter
from sim.recording.columns import ColumnBuffer
from sim.types import RoadMap, Snapshot

if TYPE_CHECKING:
    from sim.perception.tracker import Tracks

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
    min_maneuver_prob: float  # of a mode, to draw its member trajectories
    max_maneuvers: int  # modes drawn per agent, most likely first
    trail_every_step: bool
    observed: bool


DETAILS: dict[str, Detail] = {
    "low": Detail(0.5, 40.0, 12, 0.1, 2, trail_every_step=False, observed=False),
    "full": Detail(0.0, math.inf, 1_000_000, 0.0, 1_000_000, trail_every_step=True, observed=True),
}


STYLES: dict[str, Callable[[], rr.AsComponents]] = {
    "world/ego": lambda: rr.LineStrips2D.from_fields(
        colors=layers.EGO_COLOR, radii=0.2, labels="ego"
    ),
    "world/relevant": lambda: rr.LineStrips2D.from_fields(colors=[255, 255, 0, 255], radii=0.15),
    "world/trails": lambda: rr.LineStrips2D.from_fields(radii=0.1),
    "world/signals": lambda: rr.Points2D.from_fields(radii=0.8),
    "world/observed": lambda: rr.Points2D.from_fields(colors=[255, 255, 255, 200], radii=0.3),
    "pred/mean": lambda: rr.LineStrips2D.from_fields(radii=0.2),
    "pred/fpe_ellipse": lambda: rr.LineStrips2D.from_fields(radii=0.1),
    **{f"pred/members/{m}": lambda: rr.LineStrips2D.from_fields(radii=0.08) for m in MANEUVERS},
}
"""Static constants of the per-step entities (logged once, at the entity's first row);
``pred/members/<mode>`` of unnamed modes share the maneuvers' style."""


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
        self.agents = AgentPainter(rec, columns)
        self._styled: set[str] = set()
        # unit circles for the relevant-agent ring: (17, 2)
        angle = np.linspace(0.0, 2.0 * np.pi, 17)
        self._unit_ring = np.stack([np.cos(angle), np.sin(angle)], -1)

    def _style(self, entity: str) -> None:
        """The entity's constants (:data:`STYLES`) once, static: the rows carry the rest."""
        if entity not in self._styled:
            self._styled.add(entity)
            if entity not in STYLES and entity.startswith("pred/members/"):
                entity_style = STYLES[f"pred/members/{MANEUVERS[0]}"]  # an unnamed mode
            else:
                entity_style = STYLES[entity]
            self.rec.log(entity, entity_style(), static=True)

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
            # unlabelled: their labels piled up in the junction; the selection panel names them
            info = rr.DynamicArchetype(
                "ConflictZone",
                components={
                    "movement": [z.movement for z in road_map.conflict_zones],
                    "ego_s_m": [float(z.ego_s_m) for z in road_map.conflict_zones],
                    "radius_m": [float(z.radius_m) for z in road_map.conflict_zones],
                },
            )
            rec.log(
                "map/conflict_zones",
                rr.LineStrips2D(zones, colors=[255, 80, 200, 200]),
                info,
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

    def log_scene(
        self,
        truth: Snapshot,
        observed: Snapshot | None,
        relevant_id: int,
        tracks: Tracks | None = None,
    ) -> None:
        """Agents and tracks (:class:`~sim.recording.agents.AgentPainter`), ego, trails,
        signal heads, the relevant agent's ring (round its track when there are tracks: the
        gate's ids are then track ids), observed centres (full detail)."""
        t, buf = float(truth.t_s), self.columns
        strips = rr.LineStrips2D
        outline = layers.footprints(truth.xy, truth.heading, truth.size)  # (N, 6, 2)
        if truth.has_ego:
            self._style("world/ego")
            buf.rows("world/ego", strips, t, 1, strips=outline[truth.ego : truth.ego + 1])
        self.agents.log(t, truth, outline, tracks)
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
            self._style("world/signals")
            grey = (200, 200, 200, 255)
            sig_colors = np.array(
                [layers.SIGNAL_COLORS.get(str(s), grey) for s in truth.signal_state], np.uint8
            )
            buf.rows(
                "world/signals",
                rr.Points2D,
                t,
                sig_colors.shape[0],
                positions=truth.signal_xy,
                colors=sig_colors,
            )
        self._style("world/relevant")
        perceived = tracks.snapshot if tracks is not None else truth
        row = perceived.index_of(relevant_id) if relevant_id >= 0 else -1
        if row >= 0:
            radius = 0.6 * float(perceived.size[row, 0]) + 1.0
            ring = (perceived.xy[row] + radius * self._unit_ring)[None]  # (1, 17, 2)
            buf.rows("world/relevant", strips, t, 1, strips=ring)
        else:
            buf.rows("world/relevant", strips, t, 0, strips=np.zeros((0, 17, 2)))
        if self.detail.observed and observed is not None:
            self._style("world/observed")
            buf.rows("world/observed", rr.Points2D, t, observed.num_agents, positions=observed.xy)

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
        self._style("world/trails")
        self.columns.rows(
            "world/trails",
            rr.LineStrips2D,
            float(truth.t_s),
            strips.shape[0],
            strips=strips,
            colors=colors,
        )

    def drawn_agents(
        self, pred: Prediction, scene: Snapshot, relevant_id: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(keep, start, usable)``: indices into ``pred``'s agents whose predictions are
        drawn at this detail level (usable ones only), ``(N, 2)`` the positions in ``scene``
        the trajectories start from (NaN where ``scene`` lacks the agent), and ``(N,)``
        :meth:`~predictors.base.Prediction.usable_agents`."""
        d = self.detail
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
        usable = pred.usable_agents()
        return keep[usable[keep]], start, usable

    def log_prediction(
        self, t_s: float, pred: Prediction, scene: Snapshot, relevant_id: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Member trajectories per mode, ensemble mean, FPE ellipse, relevant agent's probs.

        Any number of modes and horizon: named maneuvers keep their names and colours
        (``pred/members/left``), unnamed modes are drawn as ``pred/members/mode_<z>`` in
        cycled colours (the agents' labels tag them ``m<z>``; the ranks of
        :meth:`~predictors.base.Prediction.rank_aligned` are not tagged). ``scene`` gives the
        current positions the trajectories start from (what the predictor saw: the observed
        agents, or the tracks). Returns ``(keep, usable)`` of :meth:`drawn_agents`.

        Raises:
            PredictorError: an ensemble whose modes are not aligned across members (its
                ensemble mean per mode is undefined).
        """
        d, buf, t = self.detail, self.columns, float(t_s)
        strips_type = rr.LineStrips2D
        keep, start, usable = self.drawn_agents(pred, scene, relevant_id)
        shown = pred.select(keep)
        probs, traj, start = shown.probs, shown.traj, start[keep]
        names, z_count = pred.mode_names, pred.num_modes
        rgb = layers.mode_colors(names, z_count)  # (Z, 3)
        rgba = np.concatenate([rgb, np.full((z_count, 1), 255, np.uint8)], axis=1)
        mean_probs = shown.mean_probs()  # (n, Z)
        # Rank of each mode per agent (0 = most likely): draw the top max_maneuvers.
        rank = np.argsort(np.argsort(-mean_probs, axis=-1), axis=-1)  # (n, Z)
        for z, key in enumerate(layers.mode_keys(names, z_count)):
            entity = f"pred/members/{key}"
            self._style(entity)
            drawn = (mean_probs[:, z] >= d.min_maneuver_prob) & (rank[:, z] < d.max_maneuvers)
            strips, colors = layers.member_strips(
                traj[:, drawn], start[drawn], probs[:, drawn], z, rgb
            )
            buf.rows(entity, strips_type, t, strips.shape[0], strips=strips, colors=colors)
        best = shown.top_mode()  # (n,)
        means = layers.mean_strips(shown.top_traj(), start)
        self._style("pred/mean")
        buf.rows(
            "pred/mean",
            strips_type,
            t,
            means.shape[0],
            strips=means,
            colors=rgba[best],
        )
        ellipses, ok = layers.fpe_ellipses(traj, best, segments=16)
        self._style("pred/fpe_ellipse")
        buf.rows(
            "pred/fpe_ellipse",
            strips_type,
            t,
            int(ok.sum()),
            strips=ellipses[ok],
            colors=rgba[best[ok]],
        )
        hit = np.flatnonzero(pred.ids == relevant_id)
        if hit.size:
            probs_now = pred.select(hit[:1]).mean_probs()[0]  # (Z,)
            buf.rows("relevant/maneuver_probs", rr.BarChart, t, 1, values=probs_now)
        return keep, usable
