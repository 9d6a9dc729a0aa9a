"""What an episode produced (:class:`EpisodeResult`) and how its end is read: why it ended
(:func:`end_reason`) and its metrics from the episode's records (:func:`episode_result`)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from sim.errors import SimError
from sim.metrics.episode import EpisodeMetrics
from sim.metrics.online_detection import OnlineDetection
from sim.types import DecisionLog

STAGES = ("world", "history", "predict", "detect", "plan", "record")
"""The per-step stages timed by the loop (seconds per episode, :attr:`EpisodeResult.timings_s`):
``world``; ``history`` = sensing + tracker + history; ``predict``; ``detect`` = scores,
relevance and the online detection's batched scoring; ``plan``; ``record`` = recorder +
metrics."""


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
        ego_start: where, when and how fast the ego appeared against what the scenario
            asked (the world's ``ego_start``, e.g.
            :meth:`sim.worlds.sumo.ego_control.EgoControl.start_record`); ``None`` where the
            world does not say or no ego appeared.
    """

    metrics: dict
    timings_s: dict[str, float]
    steps: int
    events: list[tuple[float, str, str]] = field(default_factory=list)
    interrupted: bool = False
    decisions: DecisionLog = field(default_factory=DecisionLog)
    ego_start: dict | None = None


class EpisodeInterrupted(KeyboardInterrupt):
    """Ctrl-C during an episode; ``result`` holds the metrics of what ran."""

    def __init__(self, result: EpisodeResult) -> None:
        super().__init__("episode interrupted")
        self.result = result


def end_reason(
    world_done: bool,
    stop_when_ego_gone: bool,
    seen_ego: bool,
    has_ego: bool,
    cleared_t_s: float | None,
    end_after_cleared_s: float | None,
    t_s: float,
) -> str:
    """Why the episode ends after the step at ``t_s`` (s): ``"horizon"`` (the world is done),
    ``"ego_left"`` (the ego was seen and is gone, with ``stop_when_ego_gone``), ``"cleared"``
    (``end_after_cleared_s`` past the ego's clearing of the junction at ``cleared_t_s``), or
    ``""``: it goes on (:class:`~sim.loop.config.LoopConfig`)."""
    margin = end_after_cleared_s
    if world_done:
        return "horizon"
    if stop_when_ego_gone and seen_ego and not has_ego:
        return "ego_left"
    if margin is not None and cleared_t_s is not None and t_s >= cleared_t_s + margin - 1e-9:
        return "cleared"
    return ""


def episode_result(
    metrics: EpisodeMetrics | None,
    decisions: DecisionLog,
    online: OnlineDetection | None,
    timings: dict[str, float],
    steps: int,
    events: list,
    interrupted: bool,
    t_start: float,
) -> EpisodeResult:
    """The result of an episode from its records: the metrics (plus the online detection's
    and the step, interruption and fault counts), the stage timings rounded to microseconds
    with ``total`` since ``t_start`` (a ``time.perf_counter()`` reading).

    Raises:
        SimError: an episode without steps that was not interrupted.
    """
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
