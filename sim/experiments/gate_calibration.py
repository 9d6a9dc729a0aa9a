"""Gate-level calibration: thresholds on the gate's own statistic, from closed-loop episodes.

The gate (:mod:`sim.gating.gate`) alarms when the *maximum* of a score over the relevant agents of
a step exceeds its threshold. A per-agent threshold at a 5 % false-alarm rate makes that
maximum exceed it on most steps when ~10 agents are relevant, so the gate would be in
fallback nearly all the time under nominal conditions. Here the statistic itself is
calibrated:

1. run ``episodes`` in-distribution closed-loop episodes (shift level 0; the ``ungated``
   policy, so the ego drives nominally; seeds ``seed, seed + 1, ...``, meant to be distinct
   from any test seeds, e.g. 1000+) with the real predictor and detector and the loop's
   default relevance rule;
2. at every *gate step* (ego present, predictor did not fail) record, for every score, the
   maximum over the relevant agents (:func:`sim.gating.gate.step_maximum`; ``-inf`` on steps with no
   relevant agent: the gate cannot alarm there);
3. threshold = the ``(1 - rate)`` quantile of those per-step maxima (numpy's ``"higher"``
   method: at most ``rate`` of the calibration steps lie strictly above it), so at level 0
   the gate alarms on about ``rate`` of the steps before its hold (hysteresis) stretches
   each alarm. If more than ``1 - rate`` of the steps have no relevant agent the quantile is
   ``-inf``; the threshold is then the smallest finite maximum (the alarm rate stays below
   ``rate``).

The result is a :class:`~detectors.calibration.GateCalibration` stored in the ``gate``
section of ``calibration.json`` (``predguard calibrate-gate``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from detectors.calibration import GateCalibration
from sim.errors import SimError
from sim.experiments.episode_pool import episode_pool
from sim.experiments.spec import RunSpec, build_components
from sim.gating.gate import step_maximum
from sim.gating.policies import GateInput, Policy
from sim.types import GateDecision

CALIBRATION_LEVEL = 0.0


class MaximaCollector(Policy):
    """The ``ungated`` policy that also records the gate statistic of every score per step.

    Attributes:
        maxima: score name -> per-step maxima over the relevant agents (``-inf``: none).
        relevant_steps: gate steps with at least one relevant agent.
    """

    name = "ungated"

    def __init__(self) -> None:
        self.maxima: dict[str, list[float]] = {}
        self.steps = 0
        self.relevant_steps = 0

    def reset(self, seed: int) -> None:
        super().reset(seed)
        self.maxima, self.steps, self.relevant_steps = {}, 0, 0

    def _decide(self, inp: GateInput) -> GateDecision:
        if inp.observed.has_ego and not inp.fault:
            has = inp.scores is not None and inp.relevant is not None and bool(np.any(inp.relevant))
            if inp.scores is not None:
                for name in inp.scores.names:
                    vals = np.asarray(inp.scores[name], dtype=np.float64)
                    value = step_maximum(vals, inp.relevant)[0] if has else -math.inf
                    self.maxima.setdefault(name, [-math.inf] * self.steps).append(value)
            for seq in self.maxima.values():  # a step without scores: no alarm possible
                if len(seq) == self.steps:
                    seq.append(-math.inf)
            self.steps += 1
            self.relevant_steps += int(has)
        return GateDecision(fallback=False, reason="nominal")


@dataclass
class EpisodeMaxima:
    """The gate statistics of one calibration episode."""

    seed: int
    maxima: dict[str, np.ndarray]
    steps: int
    relevant_steps: int
    metrics: dict = field(default_factory=dict)


def collect_episode(spec: RunSpec, seed: int) -> EpisodeMaxima:
    """Run one in-distribution (level 0) ungated episode of ``spec`` and collect its maxima."""
    from sim.loop import LoopConfig, run_episode

    parts = build_components(spec, need_calibration=False)
    scenario = spec.scenario_at(CALIBRATION_LEVEL)
    collector = MaximaCollector()
    cfg = LoopConfig(predict_every=spec.predict_every, online_detection=False)
    res = run_episode(scenario, seed, collector, parts.predictor, parts.detector, config=cfg)
    maxima = {k: np.asarray(v, dtype=np.float64) for k, v in collector.maxima.items()}
    keep = ("collision", "gate_fallback_fraction", "duration_s", "faults")
    metrics = {k: res.metrics[k] for k in keep if k in res.metrics}
    return EpisodeMaxima(seed, maxima, collector.steps, collector.relevant_steps, metrics)


def collect_maxima(spec: RunSpec, seeds: Sequence[int], workers: int = 1) -> list[EpisodeMaxima]:
    """:func:`collect_episode` for every seed, in seed order; ``workers > 1``: one
    process per episode, one thread each (:mod:`sim.experiments.episode_pool`, as sweeps)."""
    seeds = [int(s) for s in seeds]
    if workers <= 1 or len(seeds) <= 1:
        return [collect_episode(spec, s) for s in seeds]
    with episode_pool(workers) as pool:  # one episode per fresh process, as sweeps
        return list(pool.map(collect_episode, [spec] * len(seeds), seeds))


def gate_thresholds(
    maxima: Mapping[str, np.ndarray], rate: float
) -> tuple[dict[str, float], dict[str, float]]:
    """``(thresholds, achieved)`` per score from ``(M,)`` per-step maxima (``-inf``: no
    relevant agent), at a target alarm ``rate`` (see the module docstring)."""
    if not 0.0 < rate < 1.0 or not math.isfinite(rate):
        raise SimError(f"gate alarm rate must be in (0, 1), got {rate}")
    thresholds, achieved = {}, {}
    for name, v in maxima.items():
        v = np.sort(np.asarray(v, dtype=np.float64))
        if v.size == 0 or not np.isfinite(v).any():
            raise SimError(f"no step with a relevant agent to calibrate the gate on {name!r}")
        if np.isnan(v).any() or np.isposinf(v).any():
            raise SimError(f"gate statistic of {name!r} has NaN or +inf values")
        t = float(np.quantile(v, 1.0 - rate, method="higher"))
        if not math.isfinite(t):
            t = float(v[np.isfinite(v)][0])
        thresholds[name] = t
        achieved[name] = float(np.mean(v > t))
    return thresholds, achieved


def calibrate_gate(
    spec: RunSpec, seeds: Sequence[int], rate: float = 0.05, workers: int = 1
) -> tuple[GateCalibration, list[EpisodeMaxima]]:
    """Run the calibration episodes and compute the gate thresholds of every score.

    Returns:
        The :class:`GateCalibration` and the per-episode maxima it was computed from.
    """
    if not seeds:
        raise SimError("gate calibration needs at least one episode")
    episodes = collect_maxima(spec, seeds, workers)
    names = sorted(set().union(*(e.maxima for e in episodes)))
    if not names:
        raise SimError("the calibration episodes produced no scores (did the ego appear?)")
    pooled = {
        n: np.concatenate([e.maxima.get(n, np.full(e.steps, -np.inf)) for e in episodes])
        for n in names
    }
    thresholds, achieved = gate_thresholds(pooled, rate)
    order = [n for n in next(e for e in episodes if e.maxima).maxima if n in thresholds]
    order += [n for n in names if n not in order]
    gate = GateCalibration(
        thresholds={n: thresholds[n] for n in order},
        rate=float(rate),
        achieved={n: achieved[n] for n in order},
        steps=int(sum(e.steps for e in episodes)),
        relevant_steps=int(sum(e.relevant_steps for e in episodes)),
        episodes=len(episodes),
        seeds=tuple(e.seed for e in episodes),
        scenario=f"{spec.scenario}@{CALIBRATION_LEVEL:g}",
        policy=MaximaCollector.name,
    )
    return gate, episodes
