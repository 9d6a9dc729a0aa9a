"""Task relevance: an agent's uncertainty counts only while it is in doubt whether the agent
conflicts with the ego's crossing (the ``task:SCORE`` gate).

``gated:SCORE`` falls back when the score of *any* relevant agent (one whose predicted
trajectories come near the ego route, :func:`sim.gating.gate.relevant_agents`) is high, so at
a busy junction it fires on uncertain agents whose uncertainty cannot change what the ego
should do. ``task:SCORE`` watches the same score over fewer agents, by this rule:

1. **Candidates**: the relevant agents that are neither leaders in the ego's lane nor trailing
   it (:func:`sim.geometry.corridor.corridor`): the agents the planner's gap acceptance
   weighs. Leaders are followed by both planners' s-t check, trailing agents yield to the ego.
2. **Hypotheses**: every (member ``k``, mode ``z``) trajectory of a candidate is one
   hypothesis (:func:`sim.planning.mode_hypotheses.mode_hypotheses`) of weight
   ``probs[k, a, z] / K``, the ensemble's mixture.
3. **Conflict**: a hypothesis conflicts when the gap acceptance's test
   (:func:`sim.planning.crossing.zone_meetings`) finds it in a conflict zone of the ego's
   route inside the ego's window of that zone: the ego's go profile from where it is, at its
   speed, accelerating at 1.5 m/s^2 up to its speed cap (8 m/s, or its speed when faster);
   each window widened by 1 s on both sides; hypotheses continued beyond the horizon at
   their last velocity and acceleration up to 8 s, on a 0.2 s grid. The changes to the
   planner's numbers: that horizon and grid (the planner's are 10 s and 0.1 s), and an
   agent observed standing counts when its hypothesis moves (``waiting_speed_mps = 0``),
   since whether it sets off is what its uncertainty is about.
4. **Conflict probability** ``p(a) = sum_kz probs[k, a, z] / K * conflict[a, k, z]``.
5. **In doubt**: the agent is task-relevant when ``eps < p(a) < 1 - eps``
   (:attr:`TaskConfig.doubt`, 0.01: ``PlannerConfig.prob_eps / K`` for the shipped ``K = 5``,
   the smallest weight of a hypothesis the fallback planner keeps). When every hypothesis
   conflicts, the nominal plan's own (primary) hypothesis does too and it yields already;
   when none does, the agent cannot matter to the crossing. A relevant agent without a
   usable prediction stays task-relevant (fail safe: its score is the maximum).

The gate statistic is then the per-step maximum of the score over the task-relevant agents
(:func:`sim.gating.gate.step_maximum`), calibrated like the gate's (``predguard
calibrate-gate`` stores it as ``task:SCORE``). Without conflict zones on the ego's route no
agent can conflict and only faults make the task gate fall back.

Cost: one batched test of the ``A * K * Z`` hypotheses of ``A`` candidates (those of weight
below ``min_weight`` skipped). The ``task:`` policy tests only the relevant agents whose
score is above its threshold (:class:`sim.gating.policies.TaskGated`), the calibration every
relevant agent; ``bench/bench_gate.py`` measures both against the loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from predictors.base import Prediction
from sim.geometry.corridor import corridor
from sim.geometry.route import Route
from sim.planning.crossing import GapConfig, zone_meetings
from sim.planning.mode_hypotheses import mode_hypotheses
from sim.types import ConflictZone, Snapshot


def _task_gap() -> GapConfig:
    return GapConfig(horizon_s=8.0, grid_s=0.2, waiting_speed_mps=0.0)


@dataclass(frozen=True)
class TaskConfig:
    """The task rule's numbers.

    Attributes:
        doubt: ``eps``: an agent is in doubt while its conflict probability lies in
            ``(eps, 1 - eps)``.
        gap: the gap acceptance's numbers for the conflict test (``GapConfig`` defaults
            but a horizon of 8 s on a 0.2 s grid and ``waiting_speed_mps = 0``).
        min_weight: hypotheses of smaller weight ``probs / K`` are not tested (they count
            as not conflicting: ``p`` is then low by at most ``K * Z * min_weight / K``,
            4e-4 for four modes, far below ``doubt``).
        before_m: route kept before the first conflict zone for the projection, metres.
        beyond_m: route kept beyond the last conflict zone, metres.
    """

    doubt: float = 0.01
    gap: GapConfig = field(default_factory=_task_gap)
    min_weight: float = 1e-4
    before_m: float = 60.0
    beyond_m: float = 30.0


@dataclass(frozen=True)
class TaskRelevance:
    """One step's verdict.

    Attributes:
        relevant: ``(N,)`` bool over the prediction's agents: task-relevant.
        conflict: ``(N,)`` conflict probability of each candidate in [0, 1]; NaN for agents
            that are not candidates, or without a usable prediction.
    """

    relevant: np.ndarray
    conflict: np.ndarray


def task_relevance(
    observed: Snapshot,
    route: Route,
    zones: tuple[ConflictZone, ...],
    prediction: Prediction,
    relevant: np.ndarray,
    config: TaskConfig | None = None,
) -> TaskRelevance:
    """The task-relevant agents among ``relevant (N,)`` (see the module docstring).

    Args:
        observed: the observed snapshot the prediction was made from (it has the ego).
        route: the ego's route.
        zones: the road map's conflict zones along it.
        prediction: this step's prediction (any modes; ``probs`` sum to 1 per member).
        relevant: ``(N,)`` bool, the gate's relevant agents, aligned with ``prediction``.
        config: the rule's numbers.
    """
    c = config or TaskConfig()
    n = prediction.num_agents
    conflict = np.full(n, np.nan)
    relevant = np.asarray(relevant, bool)
    if n == 0 or not relevant.any() or not observed.has_ego:
        return TaskRelevance(np.zeros(n, bool), conflict)
    pred_rows = np.flatnonzero(relevant)
    obs_rows = _rows_of(observed, prediction.ids[pred_rows])
    usable = prediction.usable_agents()[pred_rows] & (obs_rows >= 0)
    out = np.zeros(n, bool)
    out[pred_rows[~usable]] = True  # fail safe: no usable prediction, its score decides
    pred_rows, obs_rows = pred_rows[usable], obs_rows[usable]
    if not zones or pred_rows.size == 0:
        conflict[pred_rows] = 0.0
        return TaskRelevance(out, conflict)
    e = observed.ego
    ego_s = float(route.project(observed.xy[e : e + 1])[0][0])
    half_len = 0.5 * float(observed.size[e, 0])
    lanes = corridor(observed, route, obs_rows, ego_s, ego_s + half_len)
    cand = ~(lanes.in_lane | lanes.trailing)
    conflict[pred_rows[~cand]] = 0.0  # leaders and trailing agents: never in doubt here
    pred_rows, obs_rows = pred_rows[cand], obs_rows[cand]
    if pred_rows.size == 0:
        return TaskRelevance(out, conflict)
    # one window per episode (the zones do not move): projected onto once, then cached
    first = min(z.ego_s_m - z.radius_m for z in zones)
    last = max(z.ego_s_m + z.radius_m for z in zones)
    win = route.window(first - c.before_m, last + c.beyond_m)
    hyp = mode_hypotheses(observed, prediction, pred_rows, obs_rows)
    k, _, n_z = prediction.probs.shape
    probs = prediction.probs[:, pred_rows].transpose(1, 0, 2).astype(np.float64)  # (A, K, Z)
    tested = np.flatnonzero(probs.reshape(-1) / k >= c.min_weight)  # (agent, member, mode)
    hits = np.zeros(probs.size, bool)
    meet = zone_meetings(observed, win, zones, hyp, tested, ego_s, c.gap)
    hits[tested] = meet.any(axis=(1, 2))
    p = np.clip((probs * hits.reshape(probs.shape)).sum(axis=(1, 2)) / k, 0.0, 1.0)
    conflict[pred_rows] = p
    out[pred_rows] = (p > c.doubt) & (p < 1.0 - c.doubt)
    return TaskRelevance(out, conflict)


def _rows_of(observed: Snapshot, ids: np.ndarray) -> np.ndarray:
    """``(len(ids),)`` row of each id in ``observed``, -1 where absent."""
    if observed.ids.size == 0:
        return np.full(ids.size, -1)
    order = observed.ids.argsort()
    pos = np.minimum(observed.ids[order].searchsorted(ids), order.size - 1)
    rows = order[pos]
    return np.where(observed.ids[rows] == ids, rows, -1)
