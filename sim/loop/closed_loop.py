"""The closed loop of one episode as a stepper (:class:`ClosedLoop`) and its driver to the end
(:func:`run_episode`); the step sequence is in :mod:`sim.loop`'s docstring.

Metrics are computed on ground truth; predictors, detector, gate and planners see only the
observed snapshot. Stage timings (:data:`~sim.loop.result.STAGES`) are accumulated per
episode, in seconds; ``reset`` (the world's start-up and warm-up) is kept apart, so the stages
are the per-step cost.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from detectors.calibration import Calibration
from detectors.detector import FailureDetector
from predictors.base import Predictor
from scenarios.spec import Backend, Scenario
from sim.errors import SimError
from sim.gating.policies import GateInput, Policy
from sim.geometry.route import Route
from sim.loop.config import LoopConfig
from sim.loop.policy_setup import resolve_policy, step_score_names
from sim.loop.prediction_stage import PredictionStage
from sim.loop.result import (
    STAGES,
    EpisodeInterrupted,
    EpisodeResult,
    end_reason,
    episode_result,
)
from sim.loop.step_view import StepSink, StepView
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
    fallback_planner,
    nominal_planner,
)
from sim.recording.recorder import NullRecorder, Recorder
from sim.seeding import episode_rng, world_seed
from sim.types import DecisionLog, Snapshot
from sim.worlds.base import World, make_world


class ClosedLoop:
    """One closed-loop episode, step by step (:func:`run_episode` drives it to the end; the
    gymnasium environments drive it one command at a time).

    ``reset()`` starts the world and returns the first step's view
    (:class:`~sim.loop.step_view.StepView`); each ``step(accel)`` advances the world by one
    step with the ego's command (default: the plan's) and returns the next view; ``done``
    says when the episode is over; ``finish()`` closes the world and the recorder and returns
    the :class:`~sim.loop.result.EpisodeResult`.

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
        sink: sees every step's truth and observation
            (:class:`~sim.loop.step_view.StepSink`).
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
        recording = not isinstance(self.rec, NullRecorder)
        self._stage: PredictionStage | None = None  # predicting and scoring, with a predictor
        if predictor is not None:
            assert detector is not None
            self._stage = PredictionStage(
                detector,
                OnlineDetection(detector) if cfg.online_detection else None,
                step_score_names(pol, recording=recording),
                tracking=cfg.tracking,
                max_agents=cfg.max_agents,
                predict_radius_m=cfg.predict_radius_m,
                timings=self.timings,
                event=self._event,
            )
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

    @property
    def online(self) -> OnlineDetection | None:
        """The online detection of the episode's predictions (``None``: off, no predictor, or
        switched off at a prediction of unnamed modes)."""
        return self._stage.online if self._stage is not None else None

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
        ego_start = getattr(self.world, "ego_start", None)  # SUMO worlds say (before close)
        self.close()
        if self.online is not None:  # the predictions still waiting for their batched scores
            tic = time.perf_counter()
            self.online.flush()
            self.timings["detect"] += time.perf_counter() - tic
        result = episode_result(
            self.metrics,
            self.decisions,
            self.online,
            self.timings,
            self.steps,
            self.events,
            self.interrupted,
            self._t_start,
        )
        result.ego_start = ego_start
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
        stage = self._stage
        if stage is not None and self.steps % cfg.predict_every == 0:
            assert self.predictor is not None  # the stage exists with a predictor
            fault = stage.update(self.predictor, obs, truth_ids, route, self.hist)
        pred, scores, relevant = None, None, None
        if stage is not None:  # this step's, or the last between predict_every steps
            pred, scores, relevant = stage.prediction, stage.scores, stage.relevant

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
        ended = end_reason(
            self.world.done,
            cfg.stop_when_ego_gone,
            self._seen_ego,
            truth.has_ego,
            self.metrics.cleared_t_s,
            cfg.end_after_cleared_s,
            truth.t_s,
        )
        if ended:
            self._ended = ended
        self._done = bool(self._ended)
        self._view = StepView(
            truth.t_s, truth, obs, pred, scores, relevant, gate, plan, np.asarray(truth_ids)
        )
        return self._view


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
