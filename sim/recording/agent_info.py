"""What the recording says about each agent: a short label and the details behind it (no rerun).

The scene's labels must stay readable where agents crowd (the junction): a label is the id and
the tag of the agent's most likely mode (``"412 L"``; a track's ``"T17 L"``), nothing more.
Everything else is an entity component the viewer's selection panel shows for the agent under
the cursor: kind and speed (:func:`agent_components`), the member-mean mode probabilities,
every uncertainty score and the gate's relevance (:class:`PredictionInfo`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from detectors.base import Scores
from predictors.base import KINDS, MANEUVERS, Prediction, rank_names
from sim.perception.tracker import TRACK_ID_BASE
from sim.recording.layers import mode_keys, rows_of

MANEUVER_TAGS: tuple[str, ...] = tuple("X" if m == "stop" else m[0].upper() for m in MANEUVERS)
"""One letter per maneuver for the labels; "stop" is X so that it differs from "straight"."""
KIND_NAMES = np.array(KINDS, dtype=object)


def mode_tags(mode_names: tuple[str, ...] | None, num_modes: int) -> tuple[str, ...]:
    """The label tag of each mode: :data:`MANEUVER_TAGS` for the named maneuvers, none for
    ranks (:func:`~predictors.base.rank_names`: the top rank says nothing about the agent),
    the first letter of other names, ``m<z>`` for unnamed modes (latent values, clusters)."""
    if mode_names == MANEUVERS:
        return MANEUVER_TAGS
    if mode_names is not None and mode_names == rank_names(num_modes):
        return ("",) * num_modes
    if mode_names is not None:
        return tuple(m[:1].upper() for m in mode_names)
    return tuple(f"m{z}" for z in range(num_modes))


@dataclass(frozen=True)
class PredictionInfo:
    """Per predicted agent, the label tag and the components of one prediction.

    Computed once per drawn prediction (:meth:`of`), then looked up for whichever rows an
    entity shows (:meth:`labels`, :meth:`components`). Every per-agent array has one row
    more than there are agents: the last row is what an agent without a prediction shows
    (NaN, ``""``, False), so that a lookup is one gather.

    Attributes:
        ids: ``(M,)`` int64 ids of the prediction's agents.
        names: the float components, in :attr:`table`'s column order: ``p_<mode>`` (the
            member-mean mode probabilities) then every score by name.
        table: ``(M + 1, len(names))`` float32 (NaN where the prediction is not usable or
            the scores lack the agent); float32 is plenty for reading and halves the
            recording's share of these columns.
        tag: ``(M + 1,)`` object, the most likely mode's tag (:func:`mode_tags`), ``""``
            where the prediction is not usable (invalid or non-finite: nothing to say).
        top_mode: ``(M + 1,)`` object, the most likely mode's name (``"left"``, ``"mode_3"``).
        relevant: ``(M + 1,)`` bool, the gate's relevance (relevant to the ego's route); all
            False when the loop passed none.
        labelled: ``(M + 1,)`` bool, the agents that get a label (those whose predictions the
            recording draws; the others' ids are in their components only).
    """

    ids: np.ndarray
    names: tuple[str, ...]
    table: np.ndarray
    tag: np.ndarray
    top_mode: np.ndarray
    relevant: np.ndarray
    labelled: np.ndarray

    @classmethod
    def of(
        cls,
        pred: Prediction,
        scores: Scores | None,
        relevance: np.ndarray | None,
        labelled: np.ndarray | None = None,
        usable: np.ndarray | None = None,
    ) -> PredictionInfo:
        """The info of ``pred`` (its scores and relevance, aligned with ``pred.ids``);
        ``labelled`` indexes the agents to label (default: every usable one); ``usable`` is
        ``pred.usable_agents()`` when the caller has it already.

        Raises:
            PredictorError: modes not aligned across members (no member-mean probability).
            ValueError: ``relevance`` of another length than the prediction's agents.
        """
        # numpy's Python-level helpers (np.stack, np.nan_to_num, np.append) cost ~0.1-0.2 ms
        # each here, the whole refresh's budget: plain array construction and indexing only
        m, z = pred.num_agents, pred.num_modes
        ok = pred.usable_agents() if usable is None else usable
        usable = np.zeros(m + 1, dtype=bool)
        usable[:m] = ok
        mean = pred.mean_probs()  # (M, Z)
        score_names = scores.names if scores is not None else ()
        table = np.full((m + 1, z + len(score_names)), np.nan, dtype=np.float32)
        table[:m, :z] = mean
        if scores is not None and score_names:
            rows = rows_of(scores.ids, pred.ids)  # (M,), -1 where the scores lack the agent
            stacked = np.array([scores.values[n] for n in score_names], dtype=np.float32).T
            found = rows >= 0
            table[:m][found, z:] = stacked[rows[found]]
        table[~usable, :z] = np.nan
        top = np.zeros(m + 1, dtype=np.int64)
        top[:m] = mean.argmax(axis=-1) if m else top[:m]
        keys = mode_keys(pred.mode_names, z)
        tag = np.array(("", *mode_tags(pred.mode_names, z)), dtype=object)[(top + 1) * usable]
        top_mode = np.array(("", *keys), dtype=object)[(top + 1) * usable]
        relevant = np.zeros(m + 1, dtype=bool)
        if relevance is not None:
            given = np.asarray(relevance, dtype=bool)
            if given.shape != (m,):
                raise ValueError(f"relevance has shape {given.shape}, expected ({m},)")
            relevant[:m] = given
        label = usable.copy()
        if labelled is not None:
            label[:] = False
            label[np.asarray(labelled, dtype=np.int64)] = True
            label &= usable
        return cls(
            ids=np.asarray(pred.ids, dtype=np.int64),
            names=(*(f"p_{k}" for k in keys), *score_names),
            table=table,
            tag=tag,
            top_mode=top_mode,
            relevant=relevant,
            labelled=label,
        )

    def cleared(self) -> PredictionInfo:
        """The same components for no agent: every row then reads "not predicted" (blanks
        what an earlier prediction left standing)."""
        return replace(
            self,
            ids=np.zeros(0, dtype=np.int64),
            table=self.table[-1:],
            tag=self.tag[-1:],
            top_mode=self.top_mode[-1:],
            relevant=self.relevant[-1:],
            labelled=self.labelled[-1:],
        )

    def rows(self, ids: np.ndarray) -> np.ndarray:
        """``(N,)`` the row of each of ``ids`` in the per-agent arrays; the "not predicted"
        row (the last) where absent. :meth:`labels` and :meth:`components` take it."""
        rows = rows_of(self.ids, ids)
        rows[rows < 0] = self.ids.size
        return rows

    def labels(self, ids: np.ndarray, rows: np.ndarray | None = None) -> list[str]:
        """``(N,)`` label texts for the agents ``ids`` (at ``rows``, :meth:`rows`):
        ``"412 L"`` (:func:`agent_label`) for the labelled agents, ``""`` for the others."""
        rows = self.rows(ids) if rows is None else rows
        out = [""] * ids.shape[0]
        (labelled,) = self.labelled[rows].nonzero()
        for i in labelled.tolist():
            out[i] = agent_label(int(ids[i]), str(self.tag[rows[i]]))
        return out

    def components(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        """The ``Prediction`` components of the agents at ``rows`` (``(N,)``, :meth:`rows`):
        ``top_mode`` (text, ``""`` when not predicted), ``p_<mode>`` and each score
        (float32, NaN when not predicted), ``relevant`` (bool)."""
        values = self.table[rows]  # (N, C), one gather for every float component
        out: dict[str, np.ndarray] = {"top_mode": self.top_mode[rows]}
        out.update({name: values[:, j] for j, name in enumerate(self.names)})
        out["relevant"] = self.relevant[rows]
        return out


def agent_label(agent_id: int, tag: str = "") -> str:
    """``"412 L"``: the id and the top mode's tag (just the id without a tag); track ids (at
    least :data:`~sim.perception.tracker.TRACK_ID_BASE`) read ``T<id - TRACK_ID_BASE>``."""
    text = f"T{agent_id - TRACK_ID_BASE}" if agent_id >= TRACK_ID_BASE else str(agent_id)
    return f"{text} {tag}" if tag else text


def agent_components(ids: np.ndarray, kind: np.ndarray) -> dict[str, np.ndarray]:
    """The ``Agent`` components that change only with the set of agents: ``id`` (int64) and
    ``kind`` (text, :data:`~predictors.base.KINDS`)."""
    kinds = KIND_NAMES[np.minimum(np.maximum(kind, 0), len(KINDS) - 1)]
    return {"id": np.asarray(ids, dtype=np.int64), "kind": kinds}
