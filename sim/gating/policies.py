"""Policies, selected by name: who decides between the nominal and the fallback plan.

- ``ungated``: always nominal (a predictor fault is logged; the nominal planner then
  treats every agent at constant velocity).
- ``gated:SCORE``: the :class:`~sim.gating.gate.Gate` on any registered score, with its calibrated
  threshold (the loop passes the gate-level threshold of ``calibration.json``'s ``gate``
  section when present, else the per-agent one; see :mod:`sim.gating.gate`).
- ``task:SCORE``: the same gate over the *task-relevant* agents only, those whose conflict
  with the ego's crossing is in doubt (:mod:`sim.gating.task` states the rule); its threshold
  is the gate-level ``task:SCORE`` one of ``calibration.json`` when calibrated, else that of
  ``gated:SCORE`` (the statistic is the same score over fewer agents, so it alarms at most as
  often).
- ``fallback``: always conservative.
- ``random:RATE``: falls back at random, seeded, for the gate's hold time per activation,
  so that on average a fraction ``RATE`` of the steps are in fallback (chance at a gated
  policy's own activation rate; ``random:auto`` in sweeps resolves to that rate).
  ``random:RATE:HOLD_S`` holds each activation ``HOLD_S`` seconds instead: a twin that also
  matches a gate's mean spell (a gate's spells outlast its hold while the uncertainty
  persists, so a twin at the hold switches more often than its gate).
- ``oracle``: fallback exactly when a relevant agent's most likely predicted maneuver
  differs from its ground-truth route maneuver (``Snapshot.route_maneuver``); only for
  predictors of the named maneuvers (a :class:`~sim.errors.SimError` otherwise).

Every policy but ``ungated`` falls back on a predictor fault (reason ``"fault"``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from detectors.base import Scores
from predictors.base import Prediction
from sim.errors import SimError
from sim.gating.gate import Gate
from sim.gating.task import TaskConfig, task_relevance
from sim.geometry.route import Route
from sim.seeding import episode_rng
from sim.types import GateDecision, RoadMap, Snapshot

POLICY_KINDS = ("ungated", "gated:SCORE", "task:SCORE", "fallback", "random:RATE", "oracle")
GATE_KINDS = ("gated", "task")
"""Policy kinds that watch a score at a calibrated threshold."""
DEFAULT_HOLD_S = 1.0


@dataclass(frozen=True)
class GateInput:
    """What a policy sees at one step.

    Attributes:
        t_s: simulation time, seconds.
        observed: the observed snapshot (``route_maneuver`` is there for the oracle only).
        prediction: this step's prediction, ``None`` when nothing was predicted or it failed.
        scores: this step's scores, aligned with ``prediction``.
        relevant: ``(N,)`` bool relevant agents, aligned with ``prediction``.
        fault: the predictor raised or returned non-finite output this step.
        road_map: the episode's road map (conflict zones for ``task:``), ``None`` if unknown.
        route: the ego's route as a :class:`~sim.geometry.route.Route`, ``None`` if unknown.
    """

    t_s: float
    observed: Snapshot
    prediction: Prediction | None = None
    scores: Scores | None = None
    relevant: np.ndarray | None = None
    fault: bool = False
    road_map: RoadMap | None = None
    route: Route | None = None


class Policy:
    """Base: ``decide`` is called once per step; ``reset(seed)`` starts an episode.

    Attributes:
        name: the policy's name in outputs.
        score_name: the score it watches (``""``: none).
        required_scores: the scores ``decide`` reads from ``GateInput.scores``; the loop
            computes only these every step (``()``: none, ``None``: every applicable score,
            the safe default for a policy that may read any of them).
        needs_prediction: ``decide`` reads predictions (or scores), so the loop must be
            given a predictor.
    """

    name = "policy"
    score_name = ""
    required_scores: tuple[str, ...] | None = None
    needs_prediction = True

    def reset(self, seed: int) -> None:
        """Start an episode (the loop keeps the decisions, :class:`~sim.types.DecisionLog`)."""

    def decide(self, inp: GateInput) -> GateDecision:
        return self._decide(inp)

    def _decide(self, inp: GateInput) -> GateDecision:
        raise NotImplementedError


class Ungated(Policy):
    name = "ungated"
    required_scores = ()
    needs_prediction = False

    def _decide(self, inp: GateInput) -> GateDecision:
        return GateDecision(fallback=False, reason="nominal")


class AlwaysFallback(Policy):
    name = "fallback"
    required_scores = ()
    needs_prediction = False

    def _decide(self, inp: GateInput) -> GateDecision:
        return GateDecision(fallback=True, reason="always")


class Gated(Policy):
    def __init__(self, score_name: str, threshold: float, hold_s: float = DEFAULT_HOLD_S) -> None:
        self.name = f"gated:{score_name}"
        self.score_name = score_name
        self.required_scores = (score_name,)
        self.gate = Gate(score_name, threshold, hold_s)

    def reset(self, seed: int) -> None:
        super().reset(seed)
        self.gate.reset()

    def _decide(self, inp: GateInput) -> GateDecision:
        return self.gate.update(inp.t_s, inp.scores, inp.relevant, fault=inp.fault)


class TaskGated(Gated):
    """The gate over the task-relevant agents (:mod:`sim.gating.task`).

    Only the relevant agents whose score exceeds the threshold are tested for task relevance:
    an agent's verdict depends on its own hypotheses only, so the decision is the one of
    testing every agent, at a fraction of the cost. The decision's ``value`` is the
    triggering score on an alarm and NaN on steps where no relevant score exceeds the
    threshold (the task statistic, which cannot alarm there, is not computed).

    Raises (in ``decide``):
        SimError: a step with a prediction but no road map or route in its input (the rule
            cannot tell conflicts without them).
    """

    def __init__(
        self,
        score_name: str,
        threshold: float,
        hold_s: float = DEFAULT_HOLD_S,
        config: TaskConfig | None = None,
    ) -> None:
        super().__init__(score_name, threshold, hold_s)
        self.name = f"task:{score_name}"
        self.config = config or TaskConfig()

    def _decide(self, inp: GateInput) -> GateDecision:
        relevant = inp.relevant
        if inp.prediction is not None and inp.scores is not None and relevant is not None:
            vals = np.asarray(inp.scores[self.score_name], dtype=np.float64)
            above = np.asarray(relevant, bool) & (vals > self.gate.threshold)
            relevant = above
            if above.any():
                if inp.road_map is None or inp.route is None:
                    raise SimError(f"{self.name} needs the road map and the ego route")
                relevant = task_relevance(
                    inp.observed,
                    inp.route,
                    inp.road_map.conflict_zones,
                    inp.prediction,
                    above,
                    self.config,
                ).relevant
        return self.gate.update(inp.t_s, inp.scores, relevant, fault=inp.fault)


def needs_calibration(name: str) -> bool:
    """The policy ``name`` reads calibrated thresholds (``gated:``, ``task:``)."""
    kind, _, arg = name.strip().partition(":")
    return kind in GATE_KINDS and bool(arg)


class RandomFallback(Policy):
    """Starts a fallback of ``hold_s`` with a per-step probability giving ``rate`` on average.

    With ``n = hold_s / dt_s`` steps per activation and a start probability ``p`` per nominal
    step (the step that starts an activation is its first fallback step), a cycle is on
    average ``(1 - p) / p`` nominal steps and ``n`` fallback steps, so the expected share of
    fallback steps is ``n p / (n p + 1 - p)``; so ``p = rate / (n (1 - rate) + rate)``
    (``rate = 1``: always). (Before, ``p = rate / (n (1 - rate))`` dropped the ``- p``: the
    share came out above ``rate``, 0.965 for 0.88, so ``random:auto`` fell back more often
    than the gate it was matched to.) Its coin is the episode's ``random_policy`` stream
    (:func:`sim.seeding.episode_rng`).
    """

    required_scores = ()
    needs_prediction = False

    def __init__(self, rate: float, dt_s: float, hold_s: float = DEFAULT_HOLD_S) -> None:
        if not 0.0 <= rate <= 1.0:
            raise SimError(f"random policy rate must be in [0, 1], got {rate}")
        self.name = (
            f"random:{rate:g}" if hold_s == DEFAULT_HOLD_S else f"random:{rate:g}:{hold_s:g}"
        )
        self.rate = rate
        self.hold_steps = max(1, round(hold_s / dt_s))
        n = self.hold_steps
        self.p_start = 1.0 if rate >= 1.0 else rate / (n * (1.0 - rate) + rate)
        self._rng = episode_rng(0, "random_policy")
        self._left = 0

    def reset(self, seed: int) -> None:
        super().reset(seed)
        # its own stream, independent of the world's and the sensing model's
        self._rng = episode_rng(seed, "random_policy")
        self._left = 0

    def _decide(self, inp: GateInput) -> GateDecision:
        if inp.fault:
            return GateDecision(fallback=True, reason="fault")
        if self._left == 0 and self.rate > 0 and self._rng.random() < self.p_start:
            self._left = self.hold_steps
        if self._left > 0:
            self._left -= 1
            return GateDecision(fallback=True, reason="random")
        return GateDecision(fallback=False, reason="nominal")


class Oracle(Policy):
    name = "oracle"
    required_scores = ()

    def _decide(self, inp: GateInput) -> GateDecision:
        if inp.fault:
            return GateDecision(fallback=True, reason="fault")
        pred, obs = inp.prediction, inp.observed
        if pred is None or inp.relevant is None or obs.route_maneuver is None:
            return GateDecision(fallback=False, reason="nominal")
        if not pred.has_maneuvers:
            raise SimError(
                f"the oracle policy compares predicted maneuvers with the route's; "
                f"{pred.source or 'this predictor'} predicts {pred.num_modes} other modes"
            )
        guess = pred.top_mode()  # (N,)
        for j in np.flatnonzero(inp.relevant):
            row = obs.index_of(int(pred.ids[j]))
            truth = int(obs.route_maneuver[row]) if row >= 0 else -1
            if truth >= 0 and truth != int(guess[j]):
                return GateDecision(fallback=True, agent_id=int(pred.ids[j]), reason="oracle")
        return GateDecision(fallback=False, reason="nominal")


def valid_policy_names(score_names: tuple[str, ...]) -> str:
    names = ", ".join(f"{k}:{s}" for k in GATE_KINDS for s in score_names)
    return "ungated, fallback, oracle, random:RATE, " + names


def make_policy(
    name: str,
    *,
    thresholds: Mapping[str, float] | None,
    score_names: tuple[str, ...],
    dt_s: float,
    hold_s: float = DEFAULT_HOLD_S,
) -> Policy:
    """The policy called ``name``.

    Args:
        name: ``ungated``, ``gated:SCORE``, ``task:SCORE``, ``fallback``, ``random:RATE`` or
            ``oracle``.
        thresholds: calibrated threshold per statistic (needed by ``gated:`` and
            ``task:``): ``SCORE`` for ``gated:SCORE``, ``task:SCORE`` for ``task:SCORE``
            (else ``SCORE``'s); the loop gives
            :meth:`~detectors.calibration.Calibration.policy_thresholds` (gate-level first).
        score_names: the registered scores (for the error message and validation).
        dt_s: the world step (the random policy's clock).
        hold_s: minimum fallback time per activation (gate hysteresis, random policy).

    Raises:
        SimError: unknown policy or score (the message lists the valid ones), a score with
            no calibrated threshold, a bad rate.
    """
    name = name.strip()
    if name == "ungated":
        return Ungated()
    if name == "fallback":
        return AlwaysFallback()
    if name == "oracle":
        return Oracle()
    kind, _, arg = name.partition(":")
    if kind in GATE_KINDS and arg:
        if arg not in score_names:
            raise SimError(
                f"unknown score {arg!r} in policy {name!r}; valid policies: "
                f"{valid_policy_names(score_names)}"
            )
        th = dict(thresholds or {})
        key = name if kind == "task" and name in th else arg
        if key not in th or not math.isfinite(th[key]):
            have = ", ".join(sorted(th)) or "none"
            raise SimError(f"no calibrated threshold for score {arg!r} (calibrated: {have})")
        if kind == "task":
            return TaskGated(arg, float(th[key]), hold_s)
        return Gated(arg, float(th[key]), hold_s)
    if kind == "random" and arg:
        if arg in ("auto", "spell") or arg.startswith(("auto=", "spell=")):
            raise SimError(f"{name} is resolved by sweeps only; give a rate, e.g. random:0.2")
        rate_text, _, hold_text = arg.partition(":")
        try:
            rate = float(rate_text)
        except ValueError:
            raise SimError(f"random policy needs a rate in [0, 1], got {rate_text!r}") from None
        if hold_text:  # random:RATE:HOLD_S: the spells' length too (a spell-matched twin)
            try:
                spell = float(hold_text)
            except ValueError:
                spell = math.nan
            if not (math.isfinite(spell) and dt_s <= spell <= 600.0):
                raise SimError(
                    f"random policy hold must be seconds in [{dt_s:g}, 600], got {hold_text!r}"
                )
            return RandomFallback(rate, dt_s, spell)
        return RandomFallback(rate, dt_s, hold_s)
    raise SimError(f"unknown policy {name!r}; valid policies: {valid_policy_names(score_names)}")
