"""Rerun recordings of closed-loop runs: the scene, every member's prediction, scores and gate.

The loop calls a :class:`~sim.recording.recorder.Recorder` every step
(:mod:`sim.recording.recorder`, which
needs no ``rerun``). :class:`~sim.recording.recorder.NullRecorder` does nothing;
:class:`RerunRecorder` streams to an ``.rrd`` file through an explicit ``rr.RecordingStream``
(never the global ``rr.log``), on one timeline ``sim_time`` (seconds).

Entity paths (static = logged once with ``static=True``):

- ``map/lanes``, ``map/crossings``, ``map/stop_lines``, ``map/conflict_zones``, ``map/ego_route``,
  ``map/junction`` (static); ``meta`` (static TextDocument) plus recording property ``run``.
- ``world/agents`` ground-truth footprints coloured by kind; ``world/tracks`` the tracker's
  tracks as thin dark-cyan frames round their footprints (only when the loop tracks). Labels
  are short and only on the agents drawn with a prediction: the id and the top mode's tag
  (``"412 L"``; tracks ``"T17 L"``, track id minus 1 000 000; with tracks, ground truth goes
  unlabelled). The details are components the selection panel shows per agent: ``Agent``
  (``id``, ``kind``, ``speed_mps``; tracks add ``truth_id``, ``coasting``) and, on the agents
  the prediction is about, ``Prediction`` (``top_mode``, ``p_<mode>``, every score by name,
  ``relevant``), refreshed with the drawn prediction (:mod:`sim.recording.agents`).
- ``world/ego``, ``world/trails`` (3 s, sampled at 2 Hz), ``world/signals``,
  ``world/relevant`` (a ring round the most relevant agent, round its track with a tracker),
  ``world/observed`` (observed centres, full detail only).
- ``pred/members/<maneuver>`` every member's trajectory of that maneuver for all drawn agents
  (opacity = member probability; unnamed modes: ``pred/members/mode_<z>``; modes not
  aligned across members, such as Trajectron++'s latent draws or PGP's per-member clusters,
  by rank, :meth:`~predictors.base.Prediction.rank_aligned`: ``rank_<r>`` is each member's
  ``r``-th most probable, so ``rank_1``'s mean is the planners' primary path), ``pred/mean``
  ensemble mean of the most likely mode (unlabelled: the agents' labels name the mode),
  ``pred/fpe_ellipse`` the 2-sigma ellipse of the Gaussian fitted to the K member final
  positions (the FPE behind the score);
  ``relevant/maneuver_probs`` bar chart of the relevant agent; ``plan/speed_profile_mps``.
- Scalars: ``scores/<name>/value`` and ``scores/<name>/threshold`` (most relevant agent),
  ``gate/fallback`` (0/1), ``gate/value``, ``gate/threshold``, ``ego/speed_mps``,
  ``ego/accel_mps2``, ``ego/planned_speed_mps`` (next planned step), ``ego/min_ttc_s``
  (capped at :data:`TTC_CAP_S`).
- Every per-step layer above (scalars, scene, predictions, bar charts) is buffered in a
  :class:`~sim.recording.columns.ColumnBuffer` and sent with ``send_columns`` every 10
  simulated seconds, on close, on exceptions, on Ctrl-C and at interpreter exit; constant
  styles (radii, the ego's colour) are static, agent labels and the components indexed by
  agent are logged when the set of agents changes or a new prediction is drawn.
- ``events``: TextLog of collisions, gate on/off (agent, score, threshold), TTC breaches,
  predictor faults, and whatever the loop passes to :meth:`Recorder.log_event`.

Detail levels (:data:`DETAILS`): ``low`` (default) logs predictions at 2 Hz, only for the 12
agents nearest the ego within 40 m (plus the relevant agent), and member trajectories only of
each agent's two most likely maneuvers with mean probability >= 10 % (the mean trajectory
and ellipse of the most likely one are always drawn); ``full`` logs every prediction of
every agent and maneuver every step, trails every step and the observed positions. Scene,
scalars and events are the same at both levels.
"""

from __future__ import annotations

import atexit
import math
import weakref
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import rerun as rr

from detectors.base import Scores
from predictors.base import Prediction
from sim.errors import SimError
from sim.recording.agent_info import PredictionInfo
from sim.recording.blueprint import build_blueprint
from sim.recording.columns import ColumnBuffer
from sim.recording.events import EventWatcher
from sim.recording.recorder import EgoStatus
from sim.recording.scene import DETAILS, ScenePainter
from sim.types import GateDecision, RoadMap, Snapshot

if TYPE_CHECKING:
    from sim.perception.tracker import Tracks

TIMELINE = "sim_time"
TTC_CAP_S = 10.0
"""Minimum TTC is plotted capped at this value (``inf`` would break the plot), seconds."""
GATE_ENTITIES = ("gate/fallback", "gate/value", "gate/threshold")
EGO_ENTITIES = ("ego/speed_mps", "ego/accel_mps2", "ego/planned_speed_mps", "ego/min_ttc_s")
FOCUS_SHARE = 0.6
"""The scene opens framed on the junction centre +- this share of the observation radius (42 m
of sumo_cross's 70 m): the whole circle left ~3.7 px per metre in the default layout and the
labels of agents 3-5 m apart in the junction overlapped; the ego enters the frame ~2 s after
it appears (docs/results/recording)."""


class RerunRecorder:
    """Streams a run to ``path`` (``.rrd``); a context manager that flushes even on errors.

    Args:
        path: output file; its folder is created.
        detail: ``"low"`` (default, within the size budget) or ``"full"``.
        application_id: Rerun application id (the blueprint belongs to it).
        ttc_breach_s: a minimum TTC below this logs a "TTC breach" event, seconds.
        flush_every_s: the every-step layers (agents, ego, ring, scalars) are buffered and
            sent as columns every this many simulated seconds (and on close).
    """

    def __init__(
        self,
        path: Path,
        *,
        detail: Literal["low", "full"] = "low",
        application_id: str = "predguard",
        ttc_breach_s: float = 1.5,
        flush_every_s: float = 10.0,
    ) -> None:
        if detail not in DETAILS:
            raise SimError(f"record detail must be one of {sorted(DETAILS)}, got {detail!r}")
        self.path = Path(path)
        self.detail = DETAILS[detail]
        self.detail_name = detail
        self.ttc_breach_s = ttc_breach_s
        self.flush_every_s = flush_every_s
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SimError(f"cannot create the recording folder {self.path.parent}: {exc}") from exc
        # Few large chunks: every chunk carries a schema, so small ones blow the size budget.
        batching = rr.ChunkBatcherConfig(flush_tick=5.0, flush_num_bytes=8 << 20)
        self.rec = rr.RecordingStream(application_id, batcher_config=batching)
        self.rec.set_log_time_enabled(False)  # sim_time is the only clock we need
        self.rec.save(self.path, default_blueprint=build_blueprint())
        self._columns = ColumnBuffer(TIMELINE)
        self.painter = ScenePainter(self.rec, self.detail, self._columns)
        self._closed = False
        self._styled: set[str] = set()
        self._score_names: tuple[str, ...] = ()
        self._focus: tuple[tuple[float, float], float] | None = None
        # (score names, has gate) -> the scalar entities of one step, in value order
        self._scalar_entities: dict[tuple[tuple[str, ...], bool], tuple[str, ...]] = {}
        self._last_pred_t = -math.inf
        self._last_flush_t = math.nan  # set at the first step
        self._last_t = 0.0
        self.events = EventWatcher(ttc_breach_s)
        self.steps = 0
        # Flush on interpreter exit too (Ctrl-C outside a ``with`` block, sys.exit ...).
        self._atexit = _weak_close(self)
        atexit.register(self._atexit)

    # ---------------------------------------------------------------- context manager
    def __enter__(self) -> RerunRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc is not None and not self._closed:
            self.log_event(self._last_t, "ERROR", f"run interrupted: {type(exc).__name__}: {exc}")
        self.close()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._columns.flush(self.rec)
        self.rec.flush()
        self.rec.disconnect()
        atexit.unregister(self._atexit)

    # ---------------------------------------------------------------- static
    def log_static(self, road_map: RoadMap, meta: Mapping[str, object]) -> None:
        rec = self.rec
        info = {str(k): v for k, v in meta.items()}
        info["record_detail"] = self.detail_name
        rec.send_property("run", rr.AnyValues(**{k: _plain(v) for k, v in info.items()}))
        name = " ".join(
            f"{k}={info[k]}"
            for k in ("scenario", "shift", "shift_level", "policy", "seed")
            if k in info
        )
        if name:
            rec.send_recording_name(name)
        doc = "\n".join(
            ["| key | value |", "|---|---|", *(f"| {k} | {_plain(v)} |" for k, v in info.items())]
        )
        rec.log("meta", rr.TextDocument(doc, media_type=rr.MediaType.MARKDOWN), static=True)
        self.painter.log_map(road_map)
        # frame the scene on the junction (the approaches reach much farther): FOCUS_SHARE
        center = np.asarray(road_map.junction_center, dtype=float)
        radius_m = float(road_map.radius_m) * FOCUS_SHARE
        self._focus = ((float(center[0]), float(center[1])), radius_m)
        rec.send_blueprint(build_blueprint(self._score_names, self._focus))

    # ---------------------------------------------------------------- per step
    def log_step(
        self,
        truth: Snapshot,
        observed: Snapshot | None = None,
        prediction: Prediction | None = None,
        scores: Scores | None = None,
        gate: GateDecision | None = None,
        ego: EgoStatus | Mapping[str, Any] | None = None,
        relevant_agent_id: int = -1,
        thresholds: Mapping[str, float] | None = None,
        *,
        tracks: Tracks | None = None,
        relevance: np.ndarray | None = None,
    ) -> None:
        if self._closed:
            return
        t = self._last_t = float(truth.t_s)
        status = EgoStatus.coerce(ego)
        agents = self.painter.agents
        if prediction is not None and t - self._last_pred_t >= self.detail.pred_period_s - 1e-9:
            self._last_pred_t = t
            # the trajectories start where the predictor saw the agents
            scene = observed if observed is not None else truth
            if tracks is not None:
                scene = tracks.snapshot
            # modes that differ from member to member (latent draws, per-member clusters)
            # are drawn by rank: rank_<r> is each member's r-th most probable one
            shown = prediction.rank_aligned()
            drawn, usable = self.painter.log_prediction(t, shown, scene, relevant_agent_id)
            # the labels and components follow the drawn prediction
            info = PredictionInfo.of(shown, scores, relevance, drawn, usable)
            agents.set_prediction(info)
            if len(status.planned_speed_mps):
                self._columns.rows(
                    "plan/speed_profile_mps", rr.BarChart, t, 1, values=status.planned_speed_mps
                )
        elif prediction is None:
            agents.set_prediction(None)
        self.painter.log_scene(truth, observed, relevant_agent_id, tracks)
        self._add_scalars(t, scores, gate, status, relevant_agent_id, thresholds or {})
        for level, text in self.events.update(truth, prediction, gate, status.min_ttc_s):
            self.log_event(t, level, text)
        self.steps += 1
        if math.isnan(self._last_flush_t):
            self._last_flush_t = t
        elif t - self._last_flush_t >= self.flush_every_s:
            self._columns.flush(self.rec)
            self._last_flush_t = t

    def log_event(self, t_s: float, level: str, text: str) -> None:
        if self._closed:
            return
        # buffered like the rest: flushed with it (close, exceptions, Ctrl-C, exit)
        self._columns.rows("events", rr.TextLog, float(t_s), 1, text=[text], level=[level.upper()])

    # ---------------------------------------------------------------- scalars
    def _add_scalars(
        self,
        t: float,
        scores: Scores | None,
        gate: GateDecision | None,
        ego: EgoStatus,
        relevant_id: int,
        thresholds: Mapping[str, float],
    ) -> None:
        values: list[float] = []
        names: tuple[str, ...] = ()
        if scores is not None:
            names = scores.names
            if names != self._score_names and not set(names) <= set(self._score_names):
                self._score_names = tuple(dict.fromkeys((*self._score_names, *names)))
                self.rec.send_blueprint(build_blueprint(self._score_names, self._focus))
                for name in self._score_names:
                    self._style(f"scores/{name}/value", name, (60, 160, 255))
                    self._style(f"scores/{name}/threshold", "threshold", (255, 90, 90))
            hit = np.flatnonzero(scores.ids == relevant_id)
            row = int(hit[0]) if hit.size else -1
            nan = math.nan
            for name in names:  # value, threshold, value, threshold ...
                values.append(float(scores.values[name][row]) if row >= 0 else nan)
                values.append(float(thresholds.get(name, nan)))
        if gate is not None:
            values += [1.0 if gate.fallback else 0.0, float(gate.value), float(gate.threshold)]
        planned = float(ego.planned_speed_mps[0]) if len(ego.planned_speed_mps) else math.nan
        values += [ego.speed_mps, ego.accel_mps2, planned, min(ego.min_ttc_s, TTC_CAP_S)]
        layout = (names, gate is not None)
        entities = self._scalar_entities.get(layout)
        if entities is None:  # once per layout: scores (value, threshold), gate, ego
            per_score = ((f"scores/{n}/value", f"scores/{n}/threshold") for n in names)
            gate_part = GATE_ENTITIES if gate is not None else ()
            entities = (*(e for pair in per_score for e in pair), *gate_part, *EGO_ENTITIES)
            self._scalar_entities[layout] = entities
        self._columns.scalars(entities, t, values)

    def _style(self, entity: str, name: str, rgb: tuple[int, int, int]) -> None:
        if entity not in self._styled:
            self._styled.add(entity)
            self.rec.log(entity, rr.SeriesLines(names=name, colors=[rgb]), static=True)


def _plain(value: object) -> str | int | float | bool:
    """A property value Rerun can store: numbers and bools as is, anything else as text."""
    if isinstance(value, bool | int | float | str):
        return value
    return str(value)


def _weak_close(recorder: RerunRecorder) -> Any:
    """An atexit hook that closes ``recorder`` if it is still alive, without keeping it alive."""
    ref = weakref.ref(recorder)

    def hook() -> None:
        alive = ref()
        if alive is not None:
            alive.close()

    return hook
