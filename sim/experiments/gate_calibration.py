"""Gate-level calibration: thresholds on the gate's own statistic, from closed-loop episodes.

The gate (:mod:`sim.gating.gate`) alarms when the *maximum* of a score over the relevant agents of
a step exceeds its threshold. A per-agent threshold at a 5 % false-alarm rate makes that
maximum exceed it on most steps when ~10 agents are relevant, so the gate would be in
fallback nearly all the time under nominal conditions. Here the statistic itself is
calibrated:

1. run ``episodes`` in-distribution closed-loop episodes (shift level 0; the ``ungated``
   policy, so the ego drives nominally, or another policy, :class:`Rollouts`; seeds ``seed,
   seed + 1, ...``, meant to be distinct from any test seeds, e.g. 1000+) with the real
   predictor and detector and the loop's default relevance rule;
2. at every *gate step* (ego present, predictor did not fail) record, for every score, the
   maximum over the relevant agents (:func:`sim.gating.gate.step_maximum`; ``-inf`` on steps with no
   relevant agent: the gate cannot alarm there), and as ``task:SCORE`` the maximum over the
   task-relevant agents (:mod:`sim.gating.task`; a ``task:`` statistic without any finite
   value is left uncalibrated, and its policy uses ``SCORE``'s threshold);
3. threshold = the ``(1 - rate)`` quantile of those per-step maxima (numpy's ``"higher"``
   method: at most ``rate`` of the calibration steps lie strictly above it), so at level 0
   the gate alarms on about ``rate`` of the steps before its hold (hysteresis) stretches
   each alarm. If more than ``1 - rate`` of the steps have no relevant agent the quantile is
   ``-inf``; the threshold is then the smallest finite maximum (the alarm rate stays below
   ``rate``).

This ``quantile`` method is the default. With a target (``--target false-alarm|miss``) the
thresholds come from split conformal instead (:mod:`sim.experiments.gate_conformal`), with
a finite-sample bound; either way held-out episodes (``holdout`` seeds) report the rates
achieved. The result is a :class:`~detectors.calibration.GateCalibration` stored in the
``gate`` section of ``calibration.json`` (``predguard calibrate-gate``).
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
from sim.gating.policies import GateInput, Policy, Ungated
from sim.gating.task import TaskConfig, task_relevance
from sim.types import GateDecision

CALIBRATION_LEVEL = 0.0
TASK_PREFIX = "task:"
"""Gate statistics of ``task:SCORE`` are stored as ``task:SCORE`` beside ``SCORE``'s."""


class MaximaCollector(Policy):
    """Drives like ``driver`` (default ``ungated``) and records the gate statistics of every
    score at every gate step (ego present, no predictor fault).

    Attributes:
        maxima: statistic name -> per-step values: ``SCORE``, the maximum over the relevant
            agents (``-inf``: none, the gate cannot alarm), and, when the input carries the
            road map and route, ``task:SCORE``, the maximum over the task-relevant agents
            (:mod:`sim.gating.task`).
        times: the steps' times, seconds.
        relevant_ids, task_ids: per step, the ids of the relevant and of the task-relevant
            agents (for the failure labels of :mod:`sim.experiments.gate_conformal`).
        relevant_steps: gate steps with at least one relevant agent.
    """

    required_scores = None  # every score: each one is calibrated

    def __init__(self, driver: Policy | None = None, task: TaskConfig | None = None) -> None:
        self.driver = driver if driver is not None else Ungated()
        self.name = self.driver.name
        self.task_config = task or TaskConfig()
        self.reset(0)

    def reset(self, seed: int) -> None:
        super().reset(seed)
        self.driver.reset(seed)
        self.maxima: dict[str, list[float]] = {}
        self.times: list[float] = []
        self.relevant_ids: list[np.ndarray] = []
        self.task_ids: list[np.ndarray] = []
        self.steps = 0
        self.relevant_steps = 0

    def _decide(self, inp: GateInput) -> GateDecision:
        decision = self.driver.decide(inp)
        if inp.observed.has_ego and not inp.fault:
            self._record(inp)
        return decision

    def _record(self, inp: GateInput) -> None:
        has = inp.scores is not None and inp.relevant is not None and bool(np.any(inp.relevant))
        capable = inp.road_map is not None and inp.route is not None
        none = np.zeros(0, np.int64)
        task = None
        if has and capable and inp.prediction is not None:
            zones = inp.road_map.conflict_zones
            task = task_relevance(
                inp.observed, inp.route, zones, inp.prediction, inp.relevant, self.task_config
            ).relevant
        values: dict[str, float] = {}
        if inp.scores is not None:
            for name in inp.scores.names:
                vals = np.asarray(inp.scores[name], dtype=np.float64)
                values[name] = step_maximum(vals, inp.relevant)[0] if has else -math.inf
                if capable:
                    values[TASK_PREFIX + name] = step_maximum(vals, task)[0]
        for name, v in values.items():
            self.maxima.setdefault(name, [-math.inf] * self.steps).append(v)
        for seq in self.maxima.values():  # a step without scores: no alarm possible
            if len(seq) == self.steps:
                seq.append(-math.inf)
        ids = inp.scores.ids if inp.scores is not None else none
        self.times.append(float(inp.t_s))
        self.relevant_ids.append(np.asarray(ids)[inp.relevant] if has else none)
        self.task_ids.append(np.asarray(ids)[task] if task is not None else none)
        self.steps += 1
        self.relevant_steps += int(has)


@dataclass
class EpisodeMaxima:
    """The gate statistics of one calibration episode.

    Attributes:
        seed: the episode's seed.
        maxima: statistic name -> ``(M,)`` per-step values (see :class:`MaximaCollector`).
        steps: gate steps ``M``; relevant_steps: of those, with a relevant agent.
        metrics: a few of the episode's metrics.
        times: ``(M,)`` the steps' times, seconds.
        labels: ``"gated"`` / ``"task"`` -> ``(M,)`` int8 failure label per step over the
            relevant / task-relevant agents (1 failure, 0 none, -1 not judged;
            :func:`sim.experiments.gate_conformal.step_labels`); empty when not asked for.
    """

    seed: int
    maxima: dict[str, np.ndarray]
    steps: int
    relevant_steps: int
    metrics: dict = field(default_factory=dict)
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    labels: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class Rollouts:
    """How the calibration episodes are driven.

    Attributes:
        policy: the policy driving the ego (``ungated``; ``gated:TE`` etc. to calibrate
            again on gated rollouts, with the thresholds of the current calibration).
        level: the shift level (in distribution: 0).
        labels: also judge each step's predictions against the realized future (the
            conformal method and held-out rates need it).
        ade_m: a relevant agent's prediction failed when its ADE exceeds this (metres) or its
            maneuver is wrong.
    """

    policy: str = "ungated"
    level: float = CALIBRATION_LEVEL
    labels: bool = False
    ade_m: float = 2.0


def collect_episode(spec: RunSpec, seed: int, rollouts: Rollouts | None = None) -> EpisodeMaxima:
    """Run one calibration episode of ``spec`` and collect its gate statistics."""
    from sim.experiments.gate_conformal import step_labels
    from sim.gating.policies import needs_calibration
    from sim.loop.closed_loop import ClosedLoop
    from sim.loop.config import LoopConfig
    from sim.loop.policy_setup import resolve_policy
    from sim.loop.prediction_stage import truth_ids_for

    r = rollouts or Rollouts()
    parts = build_components(spec, need_calibration=needs_calibration(r.policy))
    scenario = spec.scenario_at(r.level)
    cfg = LoopConfig(predict_every=spec.predict_every, online_detection=r.labels)
    driver = resolve_policy(r.policy, parts.calibration, scenario.episode.step_s, cfg.hold_s)
    collector = MaximaCollector(driver)
    loop = ClosedLoop(scenario, seed, collector, parts.predictor, parts.detector, config=cfg)
    try:
        view = loop.reset()
        while not loop.done:
            done = collector.steps
            view = loop.step()
            if collector.steps > done and loop.tracker is not None:
                # the gate watched tracks; the online detection judged the world agents
                # behind them: the step's watched ids in the world's id space
                for seq in (collector.relevant_ids, collector.task_ids):
                    seq[-1] = truth_ids_for(view.observed, view.truth_ids, seq[-1])
    except BaseException:
        loop.close()
        raise
    res = loop.finish()
    maxima = {k: np.asarray(v, dtype=np.float64) for k, v in collector.maxima.items()}
    keep = ("collision", "gate_fallback_fraction", "duration_s", "faults")
    metrics = {k: res.metrics[k] for k in keep if k in res.metrics}
    times = np.asarray(collector.times, dtype=np.float64)
    labels: dict[str, np.ndarray] = {}
    if r.labels and loop.online is not None and loop.metrics is not None:
        samples = loop.online.samples(loop.metrics.tracks(), loop.dt_s)
        for group, ids in (("gated", collector.relevant_ids), ("task", collector.task_ids)):
            labels[group] = step_labels(times, ids, samples, r.ade_m, loop.dt_s)
    return EpisodeMaxima(
        seed, maxima, collector.steps, collector.relevant_steps, metrics, times, labels
    )


def collect_maxima(
    spec: RunSpec, seeds: Sequence[int], workers: int = 1, rollouts: Rollouts | None = None
) -> list[EpisodeMaxima]:
    """:func:`collect_episode` for every seed, in seed order; ``workers > 1``: one
    process per episode, one thread each (:mod:`sim.experiments.episode_pool`, as sweeps)."""
    seeds = [int(s) for s in seeds]
    r = rollouts or Rollouts()
    if workers <= 1 or len(seeds) <= 1:
        return [collect_episode(spec, s, r) for s in seeds]
    with episode_pool(workers) as pool:  # one episode per fresh process, as sweeps
        return list(pool.map(collect_episode, [spec] * len(seeds), seeds, [r] * len(seeds)))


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


@dataclass
class GateCalibrationRun:
    """What :func:`calibrate_gate` computed.

    Attributes:
        gate: the gate section.
        episodes: the calibration episodes' statistics.
        holdout: the held-out episodes' statistics (empty when none ran).
        uncalibrated: statistic name -> why it has no threshold (its policy then uses
            ``SCORE``'s: ``task:`` statistics with too few eligible steps or none finite).
    """

    gate: GateCalibration
    episodes: list[EpisodeMaxima]
    holdout: list[EpisodeMaxima] = field(default_factory=list)
    uncalibrated: dict[str, str] = field(default_factory=dict)


def failure_definition(ade_m: float) -> str:
    """The failure label in words (stored with a conformal calibration)."""
    return (
        "a gate step where a watched agent's prediction is wrong against the realized future: "
        f"maneuver label differs or ADE > {ade_m:g} m (watched: relevant agents for SCORE, "
        "task-relevant ones for task:SCORE); non-failure: every watched agent judged, none "
        "failed; one step drawn per episode"
    )


def calibrate_gate(
    spec: RunSpec,
    seeds: Sequence[int],
    rate: float = 0.05,
    workers: int = 1,
    *,
    target: str | None = None,
    rollouts: Rollouts | None = None,
    holdout: Sequence[int] = (),
) -> GateCalibrationRun:
    """Run the calibration episodes and compute the gate thresholds of every statistic.

    Args:
        spec: the run spec (predictor, weights, calibration for a gated driving policy).
        seeds: the calibration episodes' seeds.
        rate: the quantile method's target alarm fraction, or the conformal bound.
        workers: worker processes.
        target: ``None`` for the quantile method (module docstring), ``false-alarm`` or
            ``miss`` for the conformal one (:mod:`sim.experiments.gate_conformal`).
        rollouts: how the episodes are driven (policy, level, failure ADE).
        holdout: seeds of held-out episodes, driven alike, on which the achieved rates are
            measured (their own seeds: keep them apart from ``seeds``).

    Raises:
        SimError: no seed, seeds shared by calibration and hold-out, no scores, a bad rate,
            too few eligible episodes (conformal).
    """
    from sim.experiments.gate_conformal import (
        conformal_thresholds,
        holdout_rates,
    )
    from sim.experiments.sweep_cells import jsonable

    if not seeds:
        raise SimError("gate calibration needs at least one episode")
    if set(seeds) & set(holdout):
        raise SimError("the held-out seeds must differ from the calibration seeds")
    if not 0.0 < rate < 1.0 or not math.isfinite(rate):
        raise SimError(f"gate rate must be in (0, 1), got {rate}")
    r = rollouts or Rollouts()
    labelled = target is not None or bool(holdout)
    r = Rollouts(r.policy, r.level, labelled, r.ade_m)
    episodes = collect_maxima(spec, list(seeds) + list(holdout), workers, r)
    cal, held = episodes[: len(seeds)], episodes[len(seeds) :]
    names = sorted(set().union(*(e.maxima for e in cal)))
    if not names:
        raise SimError("the calibration episodes produced no scores (did the ego appear?)")
    skipped: dict[str, str] = {}
    counts: dict[str, int] = {}
    if target is None:
        pooled = {
            n: np.concatenate([e.maxima.get(n, np.full(e.steps, -np.inf)) for e in cal])
            for n in names
        }
        for n in [n for n in names if n.startswith(TASK_PREFIX)]:
            if not np.isfinite(pooled[n]).any():
                skipped[n] = "no step with a task-relevant agent"
                del pooled[n]
        thresholds, achieved = gate_thresholds(pooled, rate)
    else:
        thresholds, counts, skipped = conformal_thresholds(cal, names, rate, target)
        achieved = {}
    first = next((e for e in cal if e.maxima), cal[0])
    order = [n for n in first.maxima if n in thresholds]
    order += [n for n in names if n in thresholds and n not in order]
    check = holdout_rates(held, thresholds) if held else {}
    gate = GateCalibration(
        thresholds={n: thresholds[n] for n in order},
        rate=float(rate),
        achieved={n: achieved[n] for n in order if n in achieved},
        steps=int(sum(e.steps for e in cal)),
        relevant_steps=int(sum(e.relevant_steps for e in cal)),
        episodes=len(cal),
        seeds=tuple(e.seed for e in cal),
        scenario=f"{spec.scenario}@{r.level:g}",
        policy=r.policy,
        method="quantile" if target is None else "conformal",
        target="alarm" if target is None else target,
        failure="" if target is None else failure_definition(r.ade_m),
        samples=counts,
        holdout={"seeds": [e.seed for e in held], "rates": jsonable(check)} if held else {},
    )
    return GateCalibrationRun(gate, cal, held, skipped)
