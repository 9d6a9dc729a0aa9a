"""The gate: watch one uncertainty score of the agents that matter, fall back on an alarm.

An agent is *relevant* when any of its predicted trajectories (any member, any mode)
comes within ``distance_m`` of the stretch of ego route the ego can reach within the
horizon (:func:`relevant_agents`). The gate raises an alarm when the watched score of any
relevant agent exceeds its calibrated threshold, and keeps the fallback in charge for at
least ``hold_s`` after the last alarm (hysteresis), so a flickering score does not make the
plan chatter. A faulty prediction (exception, non-finite output) forces the fallback for
that step (reason ``"fault"``).

Which threshold: the gate's statistic is the *per-step maximum* of the score over the
relevant agents, so a threshold calibrated per agent at 5 % false alarms makes the gate
alarm on most steps when ~10 agents are relevant. ``predguard calibrate-gate`` calibrates
the maximum itself (:mod:`sim.experiments.gate_calibration`: the ``(1 - rate)`` quantile of the
per-step maximum in in-distribution closed-loop episodes) and stores it in the ``gate`` section of
``calibration.json``; ``gated:SCORE`` policies use that gate threshold when present, else
the per-agent one (:meth:`detectors.calibration.Calibration.policy_thresholds`).
:func:`step_maximum` is the statistic, shared by the gate and its calibration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from detectors.base import Scores
from predictors.base import Prediction
from sim.geometry.corridor import followers
from sim.geometry.route import Route
from sim.types import GateDecision, Snapshot

NAN = float("nan")


@dataclass(frozen=True)
class RelevanceConfig:
    """Which agents the gate watches.

    Attributes:
        distance_m: lateral distance from the route within which a predicted point counts.
        behind_m: route stretch behind the ego's centre that counts, metres.
        reach_s: the ego's reach ahead is ``max(min_ahead_m, speed * reach_s)`` plus its
            stopping distance; seconds.
        min_ahead_m: minimum route stretch ahead that counts, metres.
    """

    distance_m: float = 4.0
    behind_m: float = 5.0
    reach_s: float = 3.0
    min_ahead_m: float = 30.0


def relevant_agents(
    observed: Snapshot,
    route: Route,
    prediction: Prediction,
    config: RelevanceConfig | None = None,
) -> np.ndarray:
    """``(N,)`` bool over ``prediction`` agents: True where a predicted trajectory comes near
    the ego route ahead within the horizon (the ego itself and its followers excluded)."""
    c = config or RelevanceConfig()
    n = prediction.num_agents
    if n == 0 or not observed.has_ego:
        return np.zeros(n, dtype=bool)
    e = observed.ego
    ego_s = float(route.project(observed.xy[e])[0])
    v = float(observed.speed[e])
    ahead = max(c.min_ahead_m, v * c.reach_s) + v * v / (2.0 * 3.0)
    win = route.window(ego_s - c.behind_m, ego_s + ahead)
    traj = prediction.traj  # (K, N, Z, T, 2), any modes and horizon
    if not prediction.all_finite():  # non-finite points are sent far away, never near
        traj = np.nan_to_num(traj, nan=1e6, posinf=1e6, neginf=-1e6)
    cand = win.near(traj, c.distance_m)  # (K, N, Z, T) cheap box test first
    out = np.zeros(n, dtype=bool)
    lo, hi = ego_s - c.behind_m, ego_s + ahead
    # every candidate point at once (each projected on its own: their order does not
    # matter): a point hits near the route ahead, its agent (axis 1) is relevant
    if cand.any():
        s, d, _ = win.project(traj[cand])
        hit = (np.abs(d) <= c.distance_m) & (s >= lo) & (s <= hi)
        out[cand.nonzero()[1][hit]] = True
    out &= prediction.ids != observed.ego_id
    # the ego's followers are not relevant; only agents found relevant need the check
    check = out.nonzero()[0]
    if check.size:
        ids = prediction.ids[check]
        order = observed.ids.argsort()
        pos = np.minimum(observed.ids[order].searchsorted(ids), order.size - 1)
        rows = order[pos]
        present = observed.ids[rows] == ids
        if present.any():
            behind = followers(observed, route, ego_s, rows[present])
            out[check[present]] = ~behind
    return out


def step_maximum(values: np.ndarray, relevant: np.ndarray | None) -> tuple[float, int]:
    """``(max, index)`` of ``values (N,)`` over the ``relevant (N,)`` agents; ``(-inf, -1)``
    when none is relevant (the gate cannot alarm on that step)."""
    if relevant is None or not np.any(relevant):
        return -math.inf, -1
    idx = np.flatnonzero(relevant)
    j = int(idx[int(np.argmax(values[idx]))])
    return float(values[j]), j


class Gate:
    """Alarm when ``score_name`` of a relevant agent exceeds ``threshold``; hold ``hold_s``.

    The loop keeps the decisions (:class:`~sim.types.DecisionLog`); the gate keeps only its
    hold state.
    """

    def __init__(self, score_name: str, threshold: float, hold_s: float = 1.0) -> None:
        if not math.isfinite(threshold):
            raise ValueError(f"threshold of {score_name} must be finite, got {threshold}")
        self.score_name = score_name
        self.threshold = float(threshold)
        self.hold_s = float(hold_s)
        self._hold_until = -math.inf

    def reset(self) -> None:
        self._hold_until = -math.inf

    def update(
        self, t_s: float, scores: Scores | None, relevant: np.ndarray | None, fault: bool = False
    ) -> GateDecision:
        """The decision at ``t_s`` from this step's scores.

        Args:
            t_s: simulation time, seconds.
            scores: this step's scores (``None`` when nothing was predicted this step: the
                gate then keeps its state, which only the hold can keep in fallback).
            relevant: ``(N,)`` bool aligned with ``scores.ids``.
            fault: the predictor failed this step.
        """
        value, agent = NAN, -1
        if scores is not None and relevant is not None and np.any(relevant):
            vals = np.asarray(scores[self.score_name], dtype=np.float64)
            value, j = step_maximum(vals, relevant)
            agent = int(scores.ids[j])
        if fault:
            decision = self._decide(True, value, agent, "fault")
        elif value > self.threshold:
            self._hold_until = t_s + self.hold_s
            decision = self._decide(True, value, agent, "alarm")
        elif t_s < self._hold_until - 1e-9:
            decision = self._decide(True, value, agent, "hold")
        else:
            decision = self._decide(False, value, agent, "nominal")
        return decision

    def _decide(self, fallback: bool, value: float, agent: int, reason: str) -> GateDecision:
        return GateDecision(
            fallback=fallback,
            score_name=self.score_name,
            value=value,
            threshold=self.threshold,
            agent_id=agent,
            reason=reason,
        )
