"""A ring buffer of observed snapshots that yields predictor-ready history windows.

The world steps at ``dt_s`` (0.1 s by default); predictors see 2 Hz: ``TH = 6`` frames
``FRAME_DT_S = 0.5`` s apart, the last one "now". Frames are matched by time (step index
``round(t_s / dt_s)``), so a skipped or repeated snapshot (sensing latency at the start of an
episode) simply leaves a frame invalid instead of shifting the window.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from predictors.base import FRAME_DT_S, TH, F, PredictionInput
from sim.types import Snapshot


@dataclass(frozen=True)
class _Frame:
    """One pushed snapshot, pre-indexed for fast id lookups."""

    sorted_ids: np.ndarray  # (M,) int64 ascending
    features: np.ndarray  # (M, F) float32, rows in sorted-id order


class HistoryBuffer:
    """Keeps the last 3 s of observed snapshots and cuts ``PredictionInput`` windows.

    Args:
        dt_s: the world's step, seconds; must divide ``FRAME_DT_S``.

    Example:
        >>> import numpy as np
        >>> from sim.types import Snapshot
        >>> buf = HistoryBuffer(dt_s=0.5)
        >>> for k in range(3):
        ...     buf.push(Snapshot(t_s=0.5 * k, ids=np.array([1]), kind=np.array([0]),
        ...         xy=np.array([[float(k), 0.0]]), heading=np.zeros(1), speed=np.full(1, 2.0),
        ...         accel=np.zeros(1), size=np.ones((1, 2))))
        >>> inp = buf.window(buf.latest)
        >>> inp.valid[0].tolist()
        [False, False, False, True, True, True]
        >>> inp.hist[0, -1].tolist()
        [2.0, 0.0, 0.0, 2.0]
    """

    def __init__(self, dt_s: float) -> None:
        ratio = FRAME_DT_S / dt_s
        if dt_s <= 0 or abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(f"dt_s must be > 0 and divide {FRAME_DT_S} s, got {dt_s}")
        self.dt_s = float(dt_s)
        self.frame_steps = int(round(ratio))
        self._span_steps = (TH - 1) * self.frame_steps
        self._frames: dict[int, _Frame] = {}
        self._latest: Snapshot | None = None

    @property
    def latest(self) -> Snapshot | None:
        """The last snapshot pushed (None before the first push)."""
        return self._latest

    def __len__(self) -> int:
        return len(self._frames)

    def clear(self) -> None:
        """Forget everything (new episode)."""
        self._frames.clear()
        self._latest = None

    def _step_of(self, t_s: float) -> int:
        return int(round(t_s / self.dt_s))

    def push(self, snap: Snapshot) -> None:
        """Add one observed snapshot; frames older than the window span are dropped."""
        step = self._step_of(snap.t_s)
        order = np.argsort(snap.ids, kind="stable")
        feats = np.empty((snap.num_agents, F), dtype=np.float32)
        feats[:, 0:2] = snap.xy[order]
        feats[:, 2] = snap.heading[order]
        feats[:, 3] = snap.speed[order]
        self._frames[step] = _Frame(sorted_ids=snap.ids[order].astype(np.int64), features=feats)
        self._latest = snap
        oldest = step - self._span_steps
        for old in [s for s in self._frames if s < oldest]:
            del self._frames[old]

    def window(
        self,
        now: Snapshot,
        agent_ids: np.ndarray | None = None,
        max_agents: int | None = None,
        center_xy: np.ndarray | None = None,
    ) -> PredictionInput:
        """The 2 Hz, 3 s history of the agents present in ``now``.

        Args:
            now: the current observed snapshot (normally the last one pushed); its agents
                and features form frame ``TH - 1``, whether or not it was pushed.
            agent_ids: optional ``(A,)`` subset of agent ids; ids absent from ``now`` are
                dropped (the output's ``ids`` say which remain), order follows ``now``.
            max_agents: keep at most this many agents, the closest to ``center_xy``.
            center_xy: ``(2,)`` metres; defaults to the ego's position in ``now``.

        Returns:
            ``PredictionInput`` with ``hist (N, TH, F)`` (x, y, heading, speed; zeros where
            invalid), ``valid (N, TH)``, ``kind``, ``ids`` and ``t_s = now.t_s``.
        """
        rows = np.arange(now.num_agents)
        if agent_ids is not None:
            # np.isin's answer; comparing all pairs is cheaper for a few dozen ids
            wanted = np.asarray(agent_ids).reshape(-1)
            rows = rows[(now.ids[:, None] == wanted[None, :]).any(axis=1)]
        if max_agents is not None and rows.size > max_agents:
            if center_xy is None:
                if now.ego < 0:
                    raise ValueError("window(max_agents=...) needs center_xy when there is no ego")
                center_xy = now.xy[now.ego]
            d2 = np.sum((now.xy[rows] - np.asarray(center_xy)) ** 2, axis=1)
            rows = np.sort(rows[np.argsort(d2, kind="stable")[:max_agents]])
        ids = now.ids[rows].astype(np.int64)
        n = ids.size
        hist = np.zeros((n, TH, F), dtype=np.float32)
        valid = np.zeros((n, TH), dtype=bool)
        hist[:, -1, 0:2] = now.xy[rows]
        hist[:, -1, 2] = now.heading[rows]
        hist[:, -1, 3] = now.speed[rows]
        valid[:, -1] = True
        step_now = self._step_of(now.t_s)
        for j in range(TH - 1):
            frame = self._frames.get(step_now - (TH - 1 - j) * self.frame_steps)
            if frame is None or frame.sorted_ids.size == 0 or n == 0:
                continue
            pos = np.searchsorted(frame.sorted_ids, ids)
            pos_c = np.minimum(pos, frame.sorted_ids.size - 1)
            hit = frame.sorted_ids[pos_c] == ids
            valid[:, j] = hit
            hist[hit, j] = frame.features[pos_c[hit]]
        return PredictionInput(
            hist=hist,
            valid=valid,
            kind=now.kind[rows].astype(np.int64),
            ids=ids,
            t_s=float(now.t_s),
        )
