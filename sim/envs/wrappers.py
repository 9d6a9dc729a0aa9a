"""Wrappers of :class:`~sim.envs.intersection.IntersectionEnv`: the gate and the recording.

- :class:`GateWrapper` gates any agent the way the built-in planner is gated: the loop runs
  the given policy (``gated:TE``, ``random:0.2``, ``oracle``, ``fallback``, ``ungated``), and
  whenever the policy's decision at the current step is to fall back, the agent's action is
  replaced by the fallback planner's command at that step (``view.plan.accel_mps2``). The
  loop itself commands exactly that in ``predguard run``, so ``GateWrapper(env, "fallback")``
  drives the ego as ``run --policy fallback`` does.
- :class:`RecordRerun` writes every episode (or those ``episode_trigger`` selects) to a Rerun
  file, the same recording as ``predguard run --record`` (the loop's
  :class:`~sim.recording.rerun_recorder.RerunRecorder`, with the run's provenance).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from sim.envs.intersection import IntersectionEnv
from sim.errors import SimError


def _base(env: gym.Env) -> IntersectionEnv:
    base = env.unwrapped
    if not isinstance(base, IntersectionEnv):
        raise SimError(f"expected a predguard environment, got {type(base).__name__}")
    return base


class GateWrapper(gym.Wrapper):
    """The agent drives unless the gate falls back; then the fallback planner drives.

    ``info`` gains ``agent_accel_mps2`` (the agent's action) and ``gated`` (True when it was
    replaced by the fallback's command). The policy takes effect at the next ``reset``.

    Args:
        env: a predguard environment (possibly wrapped).
        policy: the gate policy (:mod:`sim.gating.policies`).

    Raises:
        SimError: not a predguard environment; an unknown policy or score; a gated policy
            without a calibration.
    """

    def __init__(self, env: gym.Env, policy: str = "gated:TE") -> None:
        super().__init__(env)
        _base(env).set_policy(policy)
        self.policy = policy

    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        view = _base(self.env).view
        if view is None:
            raise SimError("step() needs a reset() first")
        agent = np.asarray(action, dtype=np.float32).reshape(-1)
        gated = bool(view.gate.fallback)
        if gated:  # the fallback planner's command at this step, as the loop would give it
            # (float64: a float32 cast would move the ego off the built-in gating's path)
            action = np.array([view.plan.accel_mps2], dtype=np.float64)
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["agent_accel_mps2"] = float(agent[0]) if agent.size else float("nan")
        info["gated"] = gated
        return obs, reward, terminated, truncated, info


class RecordRerun(gym.Wrapper):
    """Write episodes to ``folder/<name_prefix>-<episode>-seed<seed>.rrd``.

    Args:
        env: a predguard environment (possibly wrapped).
        folder: where the recordings go (created).
        detail: ``low`` or ``full`` (as ``run --record-detail``).
        episode_trigger: ``episode index -> bool``, which episodes to record (default: all).
        name_prefix: the files' prefix.

    Raises:
        SimError: not a predguard environment; a bad ``detail``.
    """

    def __init__(
        self,
        env: gym.Env,
        folder: str | Path,
        *,
        detail: str = "low",
        episode_trigger: Callable[[int], bool] | None = None,
        name_prefix: str = "episode",
    ) -> None:
        super().__init__(env)
        from sim.recording.rerun_recorder import DETAILS

        if detail not in DETAILS:
            raise SimError(f"record detail must be one of {sorted(DETAILS)}, got {detail!r}")
        self.folder = Path(folder)
        self.detail = detail
        self.trigger = episode_trigger
        self.name_prefix = name_prefix
        self.paths: list[Path] = []
        _base(env).recorder_factory = self._recorder

    def _recorder(self, episode: int, seed: int):  # -> Recorder | None
        from sim.recording.recorder import NullRecorder
        from sim.recording.rerun_recorder import RerunRecorder

        if self.trigger is not None and not self.trigger(episode):
            return NullRecorder()
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / f"{self.name_prefix}-{episode:04d}-seed{seed}.rrd"
        self.paths.append(path)
        return RerunRecorder(path, detail=self.detail)  # type: ignore[arg-type]
