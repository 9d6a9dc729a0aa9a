"""The agents of the top-down scene: ground truth (``world/agents``) and, when the loop runs the
tracker, the tracks it perceived (``world/tracks``), each with short labels and its details as
components.

Per step each entity gets its footprint outlines (one strip per agent, the ego excluded: it
is ``world/ego``) and the per-step ``Agent`` components (``speed_mps``; a track's
``coasting`` too). Colours and the ``Agent`` components ``id`` and ``kind`` (a track's
``truth_id``) are logged again only when they change; labels and, on the entity the
prediction is about, the ``Prediction`` components (top mode, probabilities, scores,
relevance; :mod:`sim.recording.agent_info`) when the agents change or a new prediction is
drawn. Latest-at keeps every component aligned with the outlines: whatever is indexed by row
is logged anew whenever the rows change.

One label per agent at most, short, and only where it helps: the agents whose predictions
are drawn (the nearest at low detail) read ``"412 L"``, the others none (their ids are in
the selection panel). The prediction is about the agents the predictor saw: ground truth
without a tracker; with one, the tracks (labelled ``"T17 L"``, track ids) while ground truth
goes unlabelled, so that a track and its agent do not stack two labels. Without a tracker
nothing is logged under ``world/tracks``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr

from sim.recording import layers
from sim.recording.agent_info import PredictionInfo, agent_components
from sim.recording.columns import ColumnBuffer
from sim.types import Snapshot

if TYPE_CHECKING:
    from sim.perception.tracker import Tracks

TRUTH = "world/agents"
TRACKS = "world/tracks"
TRACK_COLOR = np.array([0, 150, 170, 255], dtype=np.uint8)
"""Tracks are dark cyan (no road-user kind's colour; readable on light and dark viewers) ..."""
TRACK_MARGIN_M = 1.0
"""... thin outlines this much longer and wider than the tracked footprint, so that a track
over its agent shows as a frame round it rather than hiding under (or hiding) the truth."""
TRACK_RADIUS_M = 0.08
TRACK_DRAW_ORDER = 25.0  # above the truth's outlines (Rerun's default is 20)


class AgentPainter:
    """Logs :data:`TRUTH` and :data:`TRACKS` every step into a :class:`ColumnBuffer`.

    Args:
        rec: the recording (static styles only; every row goes through ``columns``).
        columns: the recorder's buffer.
    """

    def __init__(self, rec: rr.RecordingStream, columns: ColumnBuffer) -> None:
        self.rec = rec
        self.columns = columns
        self.info: PredictionInfo | None = None
        self._version = 0  # bumped by every set_prediction
        self._logged: dict[str, tuple[bytes, ...]] = {}  # entity -> the ids, kinds ... logged
        self._shown: dict[str, int] = {}  # entity -> prediction version its labels show
        self._styled: set[str] = set()

    def set_prediction(self, info: PredictionInfo | None) -> None:
        """The prediction the labels and ``Prediction`` components show from now on; ``None``
        blanks them (no prediction this step) rather than leaving the last one standing."""
        if info is None:
            if self.info is None or self.info.ids.size == 0:
                return  # already blank
            info = self.info.cleared()
        self.info = info
        self._version += 1

    def log(self, t_s: float, truth: Snapshot, outline: np.ndarray, tracks: Tracks | None) -> None:
        """Outlines, labels and components of both entities at ``t_s`` (seconds);
        ``outline`` is ``(N, 6, 2)``, the footprint of every row of ``truth``
        (:func:`~sim.recording.layers.footprints`, the ego's included)."""
        predicted_truth = tracks is None
        # Labels always shown (Rerun hides every label of an entity with many instances
        # unless told otherwise): only the agents drawn with a prediction have one.
        self._style(TRUTH, lambda: rr.LineStrips2D.from_fields(show_labels=True))
        self._log_entity(TRUTH, t_s, truth, predicted_truth, outline)
        if tracks is not None:
            self._style(
                TRACKS,
                lambda: rr.LineStrips2D.from_fields(
                    radii=TRACK_RADIUS_M, show_labels=True, draw_order=TRACK_DRAW_ORDER
                ),
            )
            snap = tracks.snapshot
            others = _others(snap)
            # the world id behind a track changes only with an id switch: logged with the ids
            truth_id = np.asarray(tracks.truth_ids, dtype=np.int64)[others]
            per_step = {"coasting": np.asarray(tracks.coasting, dtype=bool)[others]}
            size = snap.size + TRACK_MARGIN_M
            frames = layers.footprints(snap.xy, snap.heading, size)
            self._log_entity(TRACKS, t_s, snap, True, frames, per_step, {"truth_id": truth_id})

    def _style(self, entity: str, style: Callable[[], rr.AsComponents]) -> None:
        """The entity's static style, once (built only then: an archetype costs ~0.1 ms)."""
        if entity not in self._styled:
            self._styled.add(entity)
            self.rec.log(entity, style(), static=True)

    def _log_entity(
        self,
        entity: str,
        t_s: float,
        snap: Snapshot,
        predicted: bool,
        outline: np.ndarray,
        per_step: dict[str, np.ndarray] | None = None,
        with_ids: dict[str, np.ndarray] | None = None,
    ) -> None:
        """One entity's rows at ``t_s``: ``outline`` ``(N, P, 2)`` for every row of ``snap``
        (the ego's is dropped), ``per_step`` ``Agent`` components every step, ``with_ids``
        ``Agent`` components logged with the ids (and part of their change test)."""
        buf, strips = self.columns, rr.LineStrips2D
        others = _others(snap)
        ids, kinds = snap.ids[others], snap.kind[others]
        n = int(ids.shape[0])
        info = self.info if predicted else None
        extra = with_ids or {}
        agents_key = (ids.tobytes(), kinds.tobytes(), *(v.tobytes() for v in extra.values()))
        changed = agents_key != self._logged.get(entity)
        if changed:  # colours, ids and kinds follow the rows
            self._logged[entity] = agents_key
            if entity == TRACKS:
                colors = np.broadcast_to(TRACK_COLOR, (n, 4))
            else:
                colors = layers.kind_colors(kinds)
            buf.rows(entity, strips, t_s, n, colors=colors)
            buf.components(entity, "Agent", t_s, n, agent_components(ids, kinds) | extra)
        if predicted and (changed or self._shown.get(entity) != self._version):
            # one label per agent in the scene: on what was predicted
            self._shown[entity] = self._version
            if info is None:
                buf.rows(entity, strips, t_s, n, labels=[""] * n)
            else:
                rows = info.rows(ids)
                buf.rows(entity, strips, t_s, n, labels=info.labels(ids, rows))
                buf.components(entity, "Prediction", t_s, n, info.components(rows))
        buf.rows(entity, strips, t_s, n, strips=outline[others])
        values = {"speed_mps": np.asarray(snap.speed, dtype=np.float32)[others]}
        buf.components(entity, "Agent", t_s, n, values | (per_step or {}))


def _others(snap: Snapshot) -> np.ndarray:
    """``(N,)`` bool: every row but the ego's."""
    mask = np.ones(snap.num_agents, dtype=bool)
    if snap.has_ego:
        mask[snap.ego] = False
    return mask
