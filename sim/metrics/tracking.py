"""How well the tracker followed the ground truth: CLEAR MOT accuracy, id switches, RMSE.

Per step, every ground-truth agent but the ego is matched to at most one reported track whose
centre is within ``match_m`` of it (Bernardin and Stiefelhagen, "Evaluating Multiple Object
Tracking Performance: The CLEAR MOT Metrics", 2008): a truth agent stays paired with the
track it was last matched to while that track is within ``match_m``; the rest are matched by
minimum total squared distance (:func:`scipy.optimize.linear_sum_assignment`, as
py-motmetrics does). Then

- a *miss* is an unmatched truth agent, a *false positive* an unmatched track;
- an *id switch* is a truth agent matched to another track than the one it was last matched to;
- ``MOTA = 1 - (misses + false positives + id switches) / truth agents`` over all steps;
- ``track_rmse_m`` is the root mean square distance of the matched pairs, metres.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import linear_sum_assignment

from sim.types import Snapshot


class TrackingMetrics:
    """Accumulates the CLEAR MOT counts of one episode.

    Args:
        match_m: largest distance of a truth agent to its track, metres.
    """

    def __init__(self, match_m: float = 2.0) -> None:
        if match_m <= 0:
            raise ValueError(f"match_m must be > 0, got {match_m}")
        self.match_m = float(match_m)
        self._last: dict[int, int] = {}  # truth id -> the track it was last matched to
        self.truth_count = self.misses = self.false_positives = self.id_switches = 0
        self._sq_err = 0.0
        self.matches = 0

    def update(self, truth: Snapshot, tracks: Snapshot) -> None:
        """Match one step's truth (``truth``) to the reported tracks (``tracks``); both
        snapshots' ego rows are left out."""
        t_rows = (
            np.flatnonzero(truth.ids != truth.ego_id)
            if truth.has_ego
            else np.arange(truth.num_agents)
        )
        k_rows = np.arange(tracks.num_agents)
        if tracks.has_ego:
            k_rows = k_rows[k_rows != tracks.ego]
        t_ids, k_ids = truth.ids[t_rows], tracks.ids[k_rows]
        dist = np.hypot(
            *(truth.xy[t_rows, None, :] - tracks.xy[None, k_rows, :]).transpose(2, 0, 1)
        )
        ok = dist <= self.match_m
        t_list, k_list = t_ids.tolist(), k_ids.tolist()  # Python ints: cheap dict keys
        pairs: dict[int, int] = {}  # truth row -> track row (local indices)
        used: set[int] = set()  # the track rows in pairs
        k_pos = {k: j for j, k in enumerate(k_list)}
        for i, tid in enumerate(t_list):  # keep established pairs that still hold
            j = k_pos.get(self._last.get(tid, -1), -1)
            if j >= 0 and j not in used and ok[i, j]:
                pairs[i] = j
                used.add(j)
        free_t = np.array([i for i in range(len(t_list)) if i not in pairs], np.int64)
        free_k = np.array([j for j in range(len(k_list)) if j not in used], np.int64)
        if free_t.size and free_k.size:
            sub = dist[np.ix_(free_t, free_k)]
            cost = np.where(sub <= self.match_m, sub**2, 1e12)  # as py-motmetrics
            a, b = linear_sum_assignment(cost)
            for i, j in zip(free_t[a], free_k[b], strict=True):
                if ok[i, j]:
                    pairs[int(i)] = int(j)
        for i, j in pairs.items():
            tid, kid = t_list[i], k_list[j]
            if tid in self._last and self._last[tid] != kid:
                self.id_switches += 1
            self._last[tid] = kid
            self._sq_err += float(dist[i, j]) ** 2
        self.truth_count += int(t_ids.size)
        self.matches += len(pairs)
        self.misses += int(t_ids.size) - len(pairs)
        self.false_positives += int(k_ids.size) - len(pairs)

    def finish(self) -> dict[str, float]:
        """``mota``, ``id_switches``, ``track_rmse_m`` and the counts behind them (NaN where
        there was nothing to count)."""
        n = self.truth_count
        mota = 1.0 - (self.misses + self.false_positives + self.id_switches) / n if n else math.nan
        rmse = math.sqrt(self._sq_err / self.matches) if self.matches else math.nan
        return {
            "mota": mota,
            "id_switches": self.id_switches,
            "track_rmse_m": rmse,
            "track_misses": self.misses,
            "track_false_positives": self.false_positives,
            "track_truth_count": n,
        }
