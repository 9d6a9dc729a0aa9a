"""``IntersectionEnv``: the closed loop (:class:`sim.loop.closed_loop.ClosedLoop`) as a gymnasium
environment.

The agent drives the ego's longitudinal acceleration; everything else is the loop of
``predguard run``: the world (SUMO or highway-env), sensing, the tracker, the predictor and
its uncertainty scores, the gate policy and the planners, the metrics and, when asked, the
Rerun recording. One environment step is one loop step (``episode.step_s``, 0.1 s).

- **Action**: ``Box([-6], [2], float32)``, the ego's acceleration in m/s^2 (the planners'
  emergency deceleration and comfortable maximum, :class:`~sim.planning.config.PlannerConfig`).
  Actions outside the box are clipped into it (``info["accel_mps2"]`` is what was applied);
  a non-finite or misshapen action is a :class:`~sim.errors.SimError`.
- **Observation**: :mod:`sim.envs.observation`.
- **Reward** (:class:`RewardConfig`), per step: ``progress_m / (target_speed_mps * step_s)``
  (about 1 per step at the cruise speed) ``- jerk_weight * min(1, (jerk / jerk_max)^2)``
  ``- brake_weight * [accel < hard_brake_mps2]`` ``- collision_penalty * [collision]``, where
  ``progress_m`` is the front bumper's advance along the route, ``jerk`` the change of the
  ego's ground-truth acceleration per second, ``jerk_max`` the planners' 8 m/s^3 and
  ``hard_brake_mps2`` the metrics' -4 m/s^2. ``collision_penalty`` is 0 by default: in the
  Safety-Gymnasium convention the collision is a *cost*, not a reward.
- **Cost** (``info["cost"]``, Safety-Gymnasium's convention: non-negative, per step, summed
  over an episode against a budget): ``cost_collision`` (1 at the step of the ego's first
  contact) ``+ cost_ttc`` (1 at every step whose ground-truth minimum TTC,
  :func:`sim.metrics.step_ttc.min_ttc_now`, is below ``ttc_breach_s``, 1.5 s as in the
  metrics' ``ttc_breach``). Both terms are also in ``info``.
- **Termination**: a collision of the ego, or route completion (the ego's front passes the
  junction's exit, the metrics' ``crossed``; or the ego leaves the simulation). **Truncation**:
  the scenario's time limit (``episode.duration_s`` after the warm-up). At either the loop is
  finished and ``info["episode_metrics"]`` holds the episode's metrics (those of ``run``).
- **info** every step: ``t_s``, ``accel_mps2`` (the command applied), ``speed_mps``,
  ``progress_m``, ``jerk_mps3``, ``hard_brake``, ``min_ttc_s``, ``collision``, the cost terms,
  ``plan_accel_mps2`` (the command of the loop's planner in charge at the new step: the
  nominal planner's, or the fallback's when the gate fell back) and ``gate`` (the policy's
  :class:`~sim.types.GateDecision` at the new step as a dict, ``None`` for a NaN value or
  threshold). Every value of a step's ``info`` is finite or ``inf`` (no NaN), so equal steps
  give equal infos.

Seeding: ``reset(seed=s)`` runs the episode of seed ``s`` (the same traffic and sensing noise
as ``predguard run --seed s``); ``reset()`` draws the next episode seed from the environment's
``np_random``. The world is opened at the first reset and reused (SUMO allows one world per
process: one SUMO environment per process, use a vector env's worker processes for more).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from sim.envs.observation import (
    DEFAULT_SCORES,
    ObservationLayout,
    RouteFrame,
    build_observation,
)
from sim.errors import SimError
from sim.gating.policies import GateInput, Policy, needs_calibration
from sim.loop.closed_loop import ClosedLoop
from sim.loop.config import LoopConfig
from sim.loop.policy_setup import resolve_policy
from sim.loop.step_view import StepView
from sim.metrics.step_ttc import min_ttc_now
from sim.planning.config import PlannerConfig
from sim.recording.recorder import Recorder
from sim.types import GateDecision

HARD_BRAKE_MPS2 = -4.0  # the episode metrics' hard-braking threshold
TTC_BREACH_S = 1.5  # the episode metrics' TTC breach level

RecorderFactory = Callable[[int, int], Recorder]
"""``(episode index, seed) -> Recorder``: the recorder of one episode."""


@dataclass(frozen=True)
class RewardConfig:
    """The reward's weights (see the module docstring; dimensionless per step)."""

    jerk_weight: float = 0.1
    brake_weight: float = 0.5
    collision_penalty: float = 0.0
    jerk_max_mps3: float = PlannerConfig().jerk_max_mps3
    hard_brake_mps2: float = HARD_BRAKE_MPS2
    ttc_breach_s: float = TTC_BREACH_S


class _WithObservedScores(Policy):
    """A policy that also has the loop compute the scores the observation shows.

    Decisions, name and reset are the wrapped policy's: the loop's gate behaves exactly as
    with the policy alone; only the set of scores computed per step grows.
    """

    def __init__(self, inner: Policy, scores: tuple[str, ...]) -> None:
        self.inner = inner
        self.name = inner.name
        self.score_name = inner.score_name
        req = inner.required_scores
        self.required_scores = None if req is None else tuple(dict.fromkeys((*req, *scores)))
        self.needs_prediction = True

    def reset(self, seed: int) -> None:
        self.inner.reset(seed)

    def decide(self, inp: GateInput) -> GateDecision:
        return self.inner.decide(inp)


def gate_info(gate: GateDecision) -> dict[str, Any]:
    """A :class:`GateDecision` as a plain dict (for ``info``), ``None`` for a NaN ``value``
    or ``threshold`` (no score watched): NaN never equals itself, and gymnasium compares
    infos for equality (its determinism checks, vector envs)."""
    out = asdict(gate)
    for key in ("value", "threshold"):
        if math.isnan(out[key]):
            out[key] = None
    return out


class IntersectionEnv(gym.Env):
    """The closed loop of one scenario as an environment (see the module docstring).

    Args:
        scenario: a preset name or a scenario TOML path.
        shift: the shift level in [0, 1].
        shift_axes: the axes to shift (a tuple or a comma-separated string; ``None``: all).
        policy: the loop's gate policy (``ungated``, ``gated:SCORE``, ``fallback``,
            ``random:RATE``, ``oracle``); it decides ``info["gate"]`` and the loop's plan,
            not the ego's command (:class:`~sim.envs.wrappers.GateWrapper` makes it so).
        predictor: a registered predictor family or ``module:attr``
            (:class:`~sim.experiments.spec.RunSpec`); it must predict the named maneuvers.
        weights, calibration: as for ``predguard run`` (``None``: the shipped ones).
        n_agents: rows of the observation's ``agents``.
        scores: the uncertainty scores in the observation (registered names).
        tracking: the loop runs the tracker (the observation then shows tracks).
        predict_every: the loop predicts every this many steps.
        episode: fields of the scenario's ``episode`` section to replace (e.g. a shorter
            ``duration_s`` or ``warmup_s``).
        reward: the reward's weights.

    Raises:
        ScenarioError: a bad scenario, level, axis or episode field.
        SimError: a bad policy, predictor or score; a gated policy without a calibration.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: str = "sumo_cross",
        shift: float = 0.0,
        shift_axes: tuple[str, ...] | str | None = None,
        *,
        policy: str = "ungated",
        predictor: str = "grip",
        weights: str | None = None,
        calibration: str | None = None,
        n_agents: int = 8,
        scores: tuple[str, ...] = DEFAULT_SCORES,
        tracking: bool = True,
        predict_every: int = 1,
        episode: dict | None = None,
        reward: RewardConfig | None = None,
    ) -> None:
        from detectors.scores import score_names
        from scenarios import parse_axes
        from sim.experiments.spec import RunSpec

        if isinstance(shift_axes, str):
            shift_axes = parse_axes(shift_axes)
        unknown = [s for s in scores if s not in score_names()]
        if unknown:
            raise SimError(f"unknown scores {unknown}; registered: {', '.join(score_names())}")
        self.spec_run = RunSpec(
            scenario,
            tuple(shift_axes) if shift_axes is not None else None,
            predictor,
            weights,
            calibration,
            predict_every,
            dict(episode or {}),
        )
        self.scenario = self.spec_run.scenario_at(shift)
        self.layout = ObservationLayout(n_agents, tuple(scores))
        self.loop_config = LoopConfig(predict_every=predict_every, tracking=tracking)
        self.reward_config = reward or RewardConfig()
        plan = PlannerConfig(target_speed_mps=self.scenario.ego.target_speed_mps)
        self.action_space = gym.spaces.Box(
            np.float32(-plan.emergency_decel_mps2), np.float32(plan.accel_max_mps2), (1,),
            dtype=np.float32,
        )  # fmt: skip
        self.observation_space = self.layout.space()
        self.recorder_factory: RecorderFactory | None = None
        self._world = None
        self._loop: ClosedLoop | None = None
        self._frame: RouteFrame | None = None
        self._episode_index = -1
        self._ended = True
        self._provenance: dict | None = None
        self.set_policy(policy)

    # ------------------------------------------------------------------------ settings
    def set_policy(self, policy: str) -> None:
        """Make ``policy`` the loop's gate policy from the next :meth:`reset` on.

        Raises:
            SimError: an unknown policy or score; a gated policy without a calibration.
        """
        from sim.experiments.spec import build_components, check_policy

        check_policy(policy)
        self.components = build_components(
            self.spec_run, need_calibration=needs_calibration(policy)
        )
        # resolved here so that a score without a threshold fails now, not at the reset
        resolve_policy(
            policy, self.components.calibration, self.scenario.episode.step_s,
            self.loop_config.hold_s,
        )  # fmt: skip
        self.policy_name = policy

    @property
    def loop(self) -> ClosedLoop | None:
        """The running episode's loop (``None`` before the first reset)."""
        return self._loop

    @property
    def view(self) -> StepView | None:
        """The current step's view (what the last observation was built from)."""
        return self._loop.view if self._loop is not None else None

    # ------------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        super().reset(seed=seed)
        episode_seed = int(seed) if seed is not None else int(self.np_random.integers(2**31))
        self._close_loop()
        if self._world is None:
            from sim.worlds.base import make_world

            self._world = make_world(self.scenario)
        parts = self.components
        policy = resolve_policy(
            self.policy_name, parts.calibration, self.scenario.episode.step_s,
            self.loop_config.hold_s,
        )  # fmt: skip
        self._episode_index += 1
        recorder, metadata = None, None
        if self.recorder_factory is not None:
            from sim.experiments.provenance import recording_properties

            recorder = self.recorder_factory(self._episode_index, episode_seed)
            metadata = recording_properties(self._run_provenance())
        self._loop = loop = ClosedLoop(
            self.scenario,
            episode_seed,
            _WithObservedScores(policy, self.layout.score_names),
            parts.predictor,
            parts.detector,
            parts.calibration,
            recorder,
            config=self.loop_config,
            world=self._world,
            metadata=metadata,
        )
        view = loop.reset()
        self._frame = RouteFrame(loop.road_map)
        while not view.truth.has_ego and not loop.done:  # the ego is not inserted yet
            view = loop.step()
        if not view.truth.has_ego:
            self._close_loop()
            raise SimError(f"seed {episode_seed}: the ego never entered the simulation")
        self._ended = False
        self._last_accel = float(view.truth.accel[view.truth.ego])
        self._front_s = self._frame.front_s(view)
        info = {"t_s": view.t_s, "seed": episode_seed, "gate": gate_info(view.gate),
                "plan_accel_mps2": float(view.plan.accel_mps2)}  # fmt: skip
        return self._observe(view), info

    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        loop = self._loop
        if loop is None or self._ended:
            raise SimError("step() needs a reset() first and an episode that has not ended")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (1,) or not np.isfinite(a[0]):
            raise SimError(f"the action must be one finite acceleration (m/s^2), got {action!r}")
        accel = float(np.clip(a[0], self.action_space.low[0], self.action_space.high[0]))
        view = loop.step(accel)
        cfg, dt = self.reward_config, self.scenario.episode.step_s
        truth = view.truth
        has_ego = truth.has_ego
        ego_id = truth.ego_id
        collision = has_ego and any(c.involves(ego_id) for c in truth.collisions)
        assert self._frame is not None
        front = self._frame.front_s(view) if has_ego else self._front_s
        progress = max(0.0, front - self._front_s)
        self._front_s = front
        ego_accel = float(truth.accel[truth.ego]) if has_ego else 0.0
        jerk = (ego_accel - self._last_accel) / dt
        self._last_accel = ego_accel
        hard = ego_accel < cfg.hard_brake_mps2
        ttc = min_ttc_now(truth, self._frame.route) if has_ego else math.inf
        cost_collision = 1.0 if collision else 0.0
        cost_ttc = 1.0 if ttc < cfg.ttc_breach_s else 0.0
        v_ref = max(self.scenario.ego.target_speed_mps, 0.1)
        reward = (
            progress / (v_ref * dt)
            - cfg.jerk_weight * min(1.0, (jerk / cfg.jerk_max_mps3) ** 2)
            - (cfg.brake_weight if hard else 0.0)
            - (cfg.collision_penalty if collision else 0.0)
        )
        completed = (not has_ego) or front >= self._frame.exit_s_m
        terminated = bool(collision or completed)
        truncated = bool(loop.done and not terminated)
        info: dict[str, Any] = {
            "t_s": view.t_s,
            "accel_mps2": accel,
            "speed_mps": float(truth.speed[truth.ego]) if has_ego else 0.0,
            "progress_m": progress,
            "jerk_mps3": jerk,
            "hard_brake": hard,
            "min_ttc_s": ttc,
            "collision": collision,
            "cost": cost_collision + cost_ttc,
            "cost_collision": cost_collision,
            "cost_ttc": cost_ttc,
            "plan_accel_mps2": float(view.plan.accel_mps2),
            "gate": gate_info(view.gate),
        }
        if terminated or truncated:
            self._ended = True
            info["episode_metrics"] = loop.finish().metrics
        # once the ego has left the simulation the last observation stands
        obs = self._observe(view) if has_ego else self._last_obs
        return obs, float(reward), terminated, truncated, info

    def close(self) -> None:
        """End the running episode (its recording is closed) and close the world."""
        self._close_loop()
        if self._world is not None:
            self._world.close()
            self._world = None
        super().close()

    # ------------------------------------------------------------------------ helpers
    def _observe(self, view: StepView) -> dict:
        assert self._frame is not None
        self._last_obs = build_observation(
            view, self._frame, self.layout, self.scenario.ego.target_speed_mps
        )
        return self._last_obs

    def _close_loop(self) -> None:
        if self._loop is not None:
            self._loop.close()  # the world is ours: the loop closes only its recorder
            self._loop = None

    def _run_provenance(self) -> dict:
        """The provenance record of the recordings (computed once: it hashes the weights)."""
        if self._provenance is None:
            from sim.experiments.provenance import provenance

            parts = self.components
            self._provenance = provenance(
                self.scenario, parts.predictor, parts.model_dir, parts.calibration_dir
            )
        return self._provenance
