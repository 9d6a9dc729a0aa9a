"""The closed loop of one episode, written out plainly (DESIGN.md, "One step of the loop").

Per step (``dt_s``, 0.1 s by default)::

    truth = world.step(accel)                      ground truth at t
    obs   = sensing.observe(truth); hist.push(obs) what the ego perceives
    inp   = hist.window(obs, max_agents=60)        2 Hz, 3 s history of the closest agents
    pred  = predictor.predict(inp)                 every `predict_every` steps
    score = detector.score(pred, names=...)        the policy's score (all when recording)
    online.add(t, pred, ...)                       kept; all scores later, in batches
    gate  = policy.decide(...)                     nominal or fallback, and why
    plan  = (fallback if gate.fallback else nominal).plan(obs, road_map, pred, gate)
    decisions.append(t, gate)                      the episode's one decision log
    sink.step(truth, obs); recorder.log_step(...); metrics.update(truth)

This one driver serves every rollout: ``run``, sweeps, the gate calibration and ``collect``.
Two seams make that possible: a ``controller`` (any :class:`~sim.planning.planner.Planner`,
e.g. the collection's :class:`~sim.planning.speed_keeper.SpeedKeeper`) drives the ego
instead of the nominal/fallback pair, and a :class:`StepSink` sees every step's truth and
observation (``collect`` cuts its scene windows there). Without a predictor (allowed for
policies that read none) nothing is predicted or scored. Every random stream comes from the
episode seed by the one rule of :mod:`sim.seeding`, so the same ``(scenario, seed)`` gives
the same traffic and the same observation noise whichever command drives it.

The detector computes only the scores the policy declares (``Policy.required_scores``;
every score when recording: the recorder plots them all); the online detection scores the
kept predictions with the full set in batched passes (:mod:`sim.metrics.online_detection`),
the same values as scoring every step.

When recording, the ego status passed to the recorder carries the ego's minimum TTC at the
step (:func:`sim.metrics.step_ttc.min_ttc_now`, ground truth), which the recorder plots and turns
into "TTC breach" events below 1.5 s.

Metrics are computed on ground truth; predictors, detector, gate and planners see only
the observed snapshot. A predictor exception or non-finite output is a *fault*: logged,
no prediction that step, the policy falls back (``"fault"``), the run goes on. Stage
timings (``world``, ``history`` = sensing + history, ``predict``, ``detect`` = scores,
relevance and the online detection's batched scoring, ``plan``, ``record`` = recorder +
metrics) are accumulated per episode, in seconds; ``reset`` (the world's start-up and
warm-up) is kept apart, so the stages are the per-step cost.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from detectors.base import Scores
from detectors.calibration import Calibration
from detectors.detector import FailureDetector
from detectors.scores import score_names
from predictors.base import Prediction, Predictor
from scenarios.spec import Backend, Scenario
from sim.errors import SimError
from sim.gating.gate import relevant_agents
from sim.gating.policies import GateInput, Policy, make_policy
from sim.geometry.route import Route
from sim.metrics.episode import EpisodeMetrics
from sim.metrics.online_detection import OnlineDetection
from sim.metrics.step_ttc import min_ttc_now
from sim.metrics.tracking import TrackingMetrics
from sim.perception.history import HistoryBuffer
from sim.perception.sensing import SensingModel
from sim.perception.tracker import Tracker, TrackerConfig
from sim.planning.planner import (
    Planner,
    PlannerConfig,
    PlanResult,
    fallback_planner,
    nominal_planner,
)
from sim.recording.recorder import NullRecorder, Recorder
from sim.seeding import episode_rng, world_seed
from sim.types import DecisionLog, GateDecision, RoadMap, Snapshot
from sim.worlds.base import World, make_world

STAGES = ("world", "history", "predict", "detect", "plan", "record")


@dataclass(frozen=True)
class LoopConfig:
    """Knobs of the loop.

    Attributes:
        predict_every: predict (and score) every this many steps; in between the last
            prediction and scores are reused.
        max_agents: agents given to the predictor (the closest to the ego).
        predict_radius_m: only agents within this distance of the ego are predicted and
            scored (``None``: all observed agents, up to ``max_agents``). The rest cannot
            reach the ego's path within the 3 s horizon except at closing speeds above
            ``radius / 3 s``; the planners treat them at constant velocity. It bounds the
            predictor's and the detector's cost by the local traffic, not the scene's.
        hold_s: the gate's minimum fallback time per activation.
        stop_when_ego_gone: end the episode once the ego has left the simulation.
        online_detection: evaluate predictions against the realized future (maneuver
            predictions only: it is switched off, with an event, at the first prediction of
            unnamed modes).
        tracking: the predictor and the planners see the tracker's tracks
            (:mod:`sim.perception.tracker`) instead of the raw detections (the default: the
            raw detections at sensing level 1 jitter standing agents into the ego's path);
            the episode's metrics then include ``mota``, ``id_switches`` and
            ``track_rmse_m`` (:mod:`sim.metrics.tracking`).
        end_after_cleared_s: end the episode this many seconds after the ego's front
            passed the junction's end (``EpisodeMetrics.cleared_t_s``, the moment
            ``crossed`` counts), ``None``: run to the horizon. Metrics then cover the
            shortened episode (``ended = "cleared"``): whatever happens to the ego later,
            downstream of the junction, is not seen.

    Every episode's metrics say why it ended (``ended``): ``"horizon"`` (the world's time
    limit, or no road user left), ``"ego_left"`` (``stop_when_ego_gone``), ``"cleared"``
    (``end_after_cleared_s``), ``"interrupted"`` (Ctrl-C) or ``"open"`` (finished by its
    driver before any of these, e.g. a gymnasium env's truncation).
    """

    predict_every: int = 1
    max_agents: int = 60
    predict_radius_m: float | None = 50.0
    hold_s: float = 1.0
    stop_when_ego_gone: bool = True
    online_detection: bool = True
    tracking: bool = True
    end_after_cleared_s: float | None = None

    def __post_init__(self) -> None:
        margin = self.end_after_cleared_s
        if margin is not None and not (math.isfinite(margin) and margin >= 0.0):
            raise SimError(f"end_after_cleared_s must be a finite number >= 0, got {margin}")


@dataclass
class EpisodeResult:
    """What one episode produced.

    Attributes:
        metrics: every metric (:class:`~sim.metrics.episode.EpisodeMetrics` plus online detection).
        timings_s: wall-clock seconds per stage (:data:`STAGES`), ``reset`` (world start-up
            and warm-up) and ``total``.
        steps: simulated steps.
        events: ``(t_s, level, text)`` faults and other notable events.
        interrupted: the episode was cut short (Ctrl-C); metrics cover what ran.
        decisions: the policy's decision at every step with an ego (the log the metrics
            were computed from).
    """

    metrics: dict
    timings_s: dict[str, float]
    steps: int
    events: list[tuple[float, str, str]] = field(default_factory=list)
    interrupted: bool = False
    decisions: DecisionLog = field(default_factory=DecisionLog)


class StepSink(Protocol):
    """Sees every step of an episode (``collect`` cuts its scene windows from it).

    ``begin`` is called once after the world's reset with the road map and the step (s),
    ``step`` once per step with the ground truth and the observed snapshot of that step
    (the sensing model's output, as the predictor and the planners saw it), after the
    step's plan. A sink must not modify either snapshot.
    """

    def begin(self, road_map: RoadMap, dt_s: float) -> None: ...

    def step(self, truth: Snapshot, observed: Snapshot) -> None: ...


class EpisodeInterrupted(KeyboardInterrupt):
    """Ctrl-C during an episode; ``result`` holds the metrics of what ran."""

    def __init__(self, result: EpisodeResult) -> None:
        super().__init__("episode interrupted")
        self.result = result


def step_score_names(policy: Policy, recording: bool) -> tuple[str, ...] | None:
    """The scores the loop computes every step: those the policy declares
    (:attr:`Policy.required_scores`), or ``None`` (every applicable score) when recording."""
    return None if recording else policy.required_scores


def resolve_policy(
    policy: Policy | str, calibration: Calibration | None, dt_s: float, hold_s: float
) -> Policy:
    """The policy object for ``policy`` (a name or a ready :class:`Policy`).

    ``gated:SCORE`` takes :meth:`Calibration.policy_thresholds`: the gate-level threshold of
    SCORE (calibrated on the per-step maximum over relevant agents, ``predguard
    calibrate-gate``) when the calibration has one, else its per-agent threshold;
    ``task:SCORE`` its own gate-level ``task:SCORE`` threshold, else SCORE's.
    """
    if isinstance(policy, Policy):
        return policy
    thresholds = calibration.policy_thresholds() if calibration is not None else None
    return make_policy(
        policy, thresholds=thresholds, score_names=score_names(), dt_s=dt_s, hold_s=hold_s
    )


@dataclass(frozen=True)
class StepView:
    """What the loop perceived and decided at one step.

    Attributes:
        t_s: simulation time of the step's ground truth, seconds.
        truth: the ground truth (for metrics and evaluation only).
        observed: what the ego perceives (sensing, then the tracker when it runs): what the
            predictor, the gate and the planners saw.
        prediction: this step's prediction (the last one between ``predict_every`` steps),
            ``None`` when nothing was predicted.
        scores: its uncertainty scores (``None`` without a prediction).
        relevant: ``(N,)`` bool over the prediction's agents, the gate's relevance.
        gate: the policy's decision.
        plan: the plan of the planner in charge (the controller, else the fallback when the
            gate fell back, else the nominal planner); ``plan.accel_mps2`` is what the ego is
            commanded next unless :meth:`ClosedLoop.step` is given another command.
        truth_ids: ``(N,)`` int64 world id behind each row of ``observed`` (the tracker's
            association; equal to ``observed.ids`` without a tracker). Evaluation only.
    """

    t_s: float
    truth: Snapshot
    observed: Snapshot
    prediction: Prediction | None
    scores: Scores | None
    relevant: np.ndarray | None
    gate: GateDecision
    plan: PlanResult
    truth_ids: np.ndarray


class ClosedLoop:
    """One closed-loop episode, step by step (:func:`run_episode` drives it to the end; the
    gymnasium environments drive it one command at a time).

    ``reset()`` starts the world and returns the first step's view; each ``step(accel)``
    advances the world by one step with the ego's command (default: the plan's) and returns
    the next view; ``done`` says when the episode is over; ``finish()`` closes the world and
    the recorder and returns the :class:`EpisodeResult`.

    Args:
        scenario: the resolved scenario (shift applied).
        seed: the episode's seed (world, sensing and a random policy draw from it, by
            :mod:`sim.seeding`).
        policy: a :class:`~sim.gating.policies.Policy` or its name (``gated:TE`` ...).
        predictor: the predictor; ``None`` predicts nothing (only for policies that need no
            prediction, :attr:`Policy.needs_prediction`).
        detector: the failure detector (default: :class:`FailureDetector` with every score).
        calibration: thresholds for ``gated:`` and ``task:`` policies.
        recorder: optional Rerun recorder (closed when the episode ends, even on Ctrl-C).
        config: loop knobs.
        world: an open world of ``scenario`` to reuse (sweeps); otherwise one is made and
            closed here.
        ssm_output: SUMO only: write SUMO's SSM device output for the ego to this file.
        controller: drives the ego instead of the nominal/fallback planners (it still gets
            the policy's decision); reset at the episode's start.
        sink: sees every step's truth and observation (:class:`StepSink`).
        metadata: extra static properties for the recorder (e.g. provenance), merged into
            the scenario, seed, policy and predictor it always gets.

    Raises:
        SimError: a policy that needs predictions without a predictor; ``step`` before
            ``reset`` or after ``done``.
    """

    def __init__(
        self,
        scenario: Scenario,
        seed: int,
        policy: Policy | str,
        predictor: Predictor | None,
        detector: FailureDetector | None = None,
        calibration: Calibration | None = None,
        recorder: Recorder | None = None,
        *,
        config: LoopConfig | None = None,
        world: World | None = None,
        ssm_output: Path | None = None,
        controller: Planner | None = None,
        sink: StepSink | None = None,
        metadata: Mapping[str, object] | None = None,
    ) -> None:
        self.cfg = cfg = config or LoopConfig()
        self.scenario, self.seed = scenario, seed
        self.rec: Recorder = recorder if recorder is not None else NullRecorder()
        self.dt_s = dt = scenario.episode.step_s
        self.policy = pol = resolve_policy(policy, calibration, dt, cfg.hold_s)
        if predictor is None and pol.needs_prediction:
            raise SimError(f"policy {pol.name} needs a predictor")
        if predictor is not None and detector is None:
            detector = FailureDetector()
        self.predictor, self.detector = predictor, detector
        self.controller, self.sink, self.metadata = controller, sink, metadata
        self._own_world = world is None
        if world is None:
            if ssm_output is not None and scenario.backend is Backend.SUMO:
                from sim.worlds.sumo.world import SumoWorld

                world = SumoWorld(scenario, ssm_output=ssm_output)
            else:
                world = make_world(scenario)
        self.world: World = world
        self.timings = dict.fromkeys(STAGES, 0.0)
        self.events: list[tuple[float, str, str]] = []
        # the recorder plots each score against the threshold the gate would use
        self._thresholds = dict(calibration.policy_thresholds()) if calibration else {}
        plan_cfg = PlannerConfig(target_speed_mps=scenario.ego.target_speed_mps)
        self.nominal, self.fallback = nominal_planner(plan_cfg), fallback_planner(plan_cfg)
        self.sensing = SensingModel(scenario.sensing, dt)  # seeded at the reset
        self.tracker = (
            Tracker(dt, TrackerConfig.for_sensing(scenario.sensing)) if cfg.tracking else None
        )
        self.tracking = TrackingMetrics() if cfg.tracking else None
        self.hist = HistoryBuffer(dt)
        online_on = cfg.online_detection and predictor is not None
        self.online = OnlineDetection(detector) if online_on else None
        recording = not isinstance(self.rec, NullRecorder)
        self._step_scores = step_score_names(pol, recording=recording)
        self.steps = 0
        self.interrupted = False
        self._seen_ego = False
        self._done = False
        self._ended = ""  # why the episode ended (LoopConfig's docstring), once done
        self._closed = False
        self._view: StepView | None = None
        self.metrics: EpisodeMetrics | None = None
        self.decisions = DecisionLog()  # the one log of the episode's decisions
        self._t_start = time.perf_counter()
        self._pred: Prediction | None = None
        self._scores: Scores | None = None
        self._relevant: np.ndarray | None = None

    # ------------------------------------------------------------------------ lifecycle
    def reset(self) -> StepView:
        """Start the world and return the first step's view."""
        self._t_start = time.perf_counter()
        tic = time.perf_counter()
        truth = self.world.reset(world_seed(self.seed))
        self.timings["reset"] = time.perf_counter() - tic  # start-up and warm-up, not a step
        self.road_map = road_map = self.world.road_map
        # a predictor that needs the map (a lane-graph predictor) is bound to the world's
        # network here: the weights fit any network, the map is the episode's
        bind = getattr(self.predictor, "for_network", None)
        net_file = getattr(self.world, "net_file", None)
        if bind is not None and net_file is not None:
            self.predictor = bind(net_file)
        self.route = Route(road_map.ego_route) if road_map.ego_route.shape[0] >= 2 else None
        self.metrics = EpisodeMetrics(road_map, self.dt_s, self.decisions)
        self.sensing.reset(episode_rng(self.seed, "sensing"))
        if self.tracker is not None:
            self.tracker.reset()
        self.policy.reset(self.seed)
        self.nominal.reset()
        self.fallback.reset()
        if self.controller is not None:
            self.controller.reset()
        if self.sink is not None:
            self.sink.begin(road_map, self.dt_s)
        meta: dict[str, object] = {
            "scenario": self.scenario.name,
            "shift_level": self.scenario.shift_level,
            "shift_axes": ",".join(self.scenario.shift_axes),
            "seed": self.seed,
            "policy": self.policy.name,
            "predictor": getattr(self.predictor, "name", "") if self.predictor else "",
        }
        meta.update(self.metadata or {})
        self.rec.log_static(road_map, meta)
        return self._perceive_decide_record(truth)

    @property
    def done(self) -> bool:
        """The episode is over (the world is done, or the ego has left)."""
        return self._done

    @property
    def view(self) -> StepView | None:
        """The last step's view (``None`` before :meth:`reset`)."""
        return self._view

    def step(self, accel_mps2: float | None = None) -> StepView:
        """Advance the world one step with the ego's command ``accel_mps2`` (m/s^2; default:
        the last plan's) and return the new step's view."""
        if self._view is None or self._done:
            raise SimError("step() needs a reset() first and an episode that is not done")
        view = self._view
        command = view.plan.accel_mps2 if accel_mps2 is None else float(accel_mps2)
        tic = time.perf_counter()
        truth = self.world.step(command if view.truth.has_ego else None)
        self.timings["world"] += time.perf_counter() - tic
        self.steps += 1
        return self._perceive_decide_record(truth)

    def close(self) -> None:
        """Close the recorder and the world if the loop opened it (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.rec.close()
        finally:
            if self._own_world:
                self.world.close()

    def finish(self) -> EpisodeResult:
        """Close (:meth:`close`), score the predictions that wait, return the result."""
        self.close()
        if self.online is not None:  # the predictions still waiting for their batched scores
            tic = time.perf_counter()
            self.online.flush()
            self.timings["detect"] += time.perf_counter() - tic
        result = _result(
            self.metrics,
            self.decisions,
            self.online,
            self.timings,
            self.steps,
            self.events,
            self.interrupted,
            self._t_start,
        )
        if result.metrics:
            ended = "interrupted" if self.interrupted else self._ended or "open"
            result.metrics["ended"] = ended
        if self.tracking is not None and result.metrics:
            result.metrics.update(self.tracking.finish())
        return result

    # ----------------------------------------------------------------------------- step
    def _event(self, t: float, level: str, text: str) -> None:
        self.events.append((t, level, text))
        self.rec.log_event(t, level, text)

    def _perceive_decide_record(self, truth: Snapshot) -> StepView:
        cfg, timings = self.cfg, self.timings
        tic = time.perf_counter()
        obs = detections = self.sensing.observe(truth)
        truth_ids = obs.ids
        tracks = None
        if self.tracker is not None:
            tracks = self.tracker.update(obs)
            obs, truth_ids = tracks.snapshot, tracks.truth_ids
        self.hist.push(obs)
        timings["history"] += time.perf_counter() - tic

        fault = False
        route = self.route
        if self.predictor is not None and self.steps % cfg.predict_every == 0:
            assert self.detector is not None
            self._pred, self._scores, self._relevant = None, None, None
            if obs.has_ego and route is not None:
                tic = time.perf_counter()
                ids = None
                if cfg.predict_radius_m is not None:
                    d_ego = np.hypot(*(obs.xy - obs.xy[obs.ego]).T)
                    ids = obs.ids[d_ego <= cfg.predict_radius_m]
                inp = self.hist.window(obs, agent_ids=ids, max_agents=cfg.max_agents)
                try:
                    out = self.predictor.predict(inp)
                    if not out.all_finite():
                        raise ValueError("non-finite prediction")
                    self._pred = out
                except Exception as exc:  # a faulty predictor must not end the run
                    fault = True
                    self._event(obs.t_s, "WARN", f"predictor fault: {type(exc).__name__}: {exc}")
                timings["predict"] += time.perf_counter() - tic
                if self._pred is not None:
                    tic = time.perf_counter()
                    pred = self._pred
                    self._scores = self.detector.score(pred, names=self._step_scores)
                    self._relevant = relevant_agents(obs, route, pred)
                    if self.online is not None and not pred.has_maneuvers:
                        # the online detection judges predicted maneuvers against the
                        # realized ones: latent modes or clusters have none to judge
                        self.online = None
                        self._event(
                            obs.t_s,
                            "INFO",
                            f"online failure detection off: {pred.source or 'the predictor'} "
                            f"predicts {pred.num_modes} unnamed modes, not maneuvers",
                        )
                    if self.online is not None:  # scored in batches unless all are here
                        full = self._scores if self._step_scores is None else None
                        judged = pred
                        if self.tracker is not None:  # judged against the agents it tracked
                            judged = replace(pred, ids=_truth_ids(obs, truth_ids, pred.ids))
                        self.online.add(obs.t_s, judged, full, self._relevant)
                    timings["detect"] += time.perf_counter() - tic
        pred, scores, relevant = self._pred, self._scores, self._relevant

        tic = time.perf_counter()
        seen = GateInput(obs.t_s, obs, pred, scores, relevant, fault, self.road_map, route)
        gate = self.policy.decide(seen)
        if self.controller is not None:
            planner = self.controller
        else:
            planner = self.fallback if gate.fallback else self.nominal
        plan = planner.plan(obs, self.road_map, pred, gate)
        timings["plan"] += time.perf_counter() - tic

        tic = time.perf_counter()
        if self.sink is not None:
            self.sink.step(truth, obs)
        if truth.has_ego:  # the gate decides about an ego: steps without one do not count
            self.decisions.append(truth.t_s, gate)
        assert self.metrics is not None
        self.metrics.update(truth)
        if self.tracking is not None:
            self.tracking.update(truth, obs)
        rec = self.rec
        if not isinstance(rec, NullRecorder):
            ego_status = None
            if truth.has_ego:
                e = truth.ego
                ego_status = {
                    "speed_mps": float(truth.speed[e]),
                    "accel_mps2": float(truth.accel[e]),
                    "planned_speed_mps": plan.planned_speed_mps,
                    # the recorder plots it and logs a TTC-breach event below 1.5 s
                    "min_ttc_s": min_ttc_now(truth, route) if route is not None else math.inf,
                }
            rec.log_step(truth, detections, pred, scores, gate, ego_status, gate.agent_id,
                         self._thresholds, tracks=tracks, relevance=relevant)  # fmt: skip
        timings["record"] += time.perf_counter() - tic

        self._seen_ego = self._seen_ego or truth.has_ego
        cleared, margin = self.metrics.cleared_t_s, cfg.end_after_cleared_s
        if self.world.done:
            self._ended = "horizon"
        elif cfg.stop_when_ego_gone and self._seen_ego and not truth.has_ego:
            self._ended = "ego_left"
        elif margin is not None and cleared is not None and truth.t_s >= cleared + margin - 1e-9:
            self._ended = "cleared"
        self._done = bool(self._ended)
        self._view = StepView(
            truth.t_s, truth, obs, pred, scores, relevant, gate, plan, np.asarray(truth_ids)
        )
        return self._view


def _truth_ids(observed: Snapshot, truth_ids: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """``(len(ids),)`` the world id behind each of ``ids`` (rows of ``observed``)."""
    order = observed.ids.argsort()
    pos = np.minimum(observed.ids[order].searchsorted(ids), order.size - 1)
    return np.asarray(truth_ids)[order[pos]].astype(np.int64)


def run_episode(*args: Any, **kwargs: Any) -> EpisodeResult:
    """Run one closed-loop episode to its end: :class:`ClosedLoop` with the same arguments,
    each step commanded by the plan in charge.

    Raises:
        SimError: a policy that needs predictions without a predictor.
        EpisodeInterrupted: on Ctrl-C, carrying the partial result.
    """
    loop = ClosedLoop(*args, **kwargs)
    try:
        loop.reset()
        while not loop.done:
            loop.step()
    except KeyboardInterrupt:
        loop.interrupted = True
    except BaseException:
        loop.close()
        raise
    result = loop.finish()
    if loop.interrupted:
        raise EpisodeInterrupted(result)
    return result


def _result(
    metrics: EpisodeMetrics | None,
    decisions: DecisionLog,
    online: OnlineDetection | None,
    timings: dict[str, float],
    steps: int,
    events: list,
    interrupted: bool,
    t_start: float,
) -> EpisodeResult:
    if metrics is None or not metrics.steps:
        if interrupted:
            return EpisodeResult({}, timings, steps, events, True, decisions)
        raise SimError("the episode produced no steps")
    m = metrics.finish()
    if online is not None:
        m.update(online.finish(metrics.tracks(), metrics.dt_s))
    timings = {k: round(v, 6) for k, v in timings.items()}
    timings["total"] = round(time.perf_counter() - t_start, 6)
    m = {k: (float(v) if isinstance(v, np.floating) else v) for k, v in m.items()}
    m["steps"] = steps
    m["interrupted"] = interrupted
    m["faults"] = sum(1 for _, lvl, txt in events if txt.startswith("predictor fault"))
    return EpisodeResult(m, timings, steps, events, interrupted, decisions)
