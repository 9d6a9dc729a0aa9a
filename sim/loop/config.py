"""The loop's knobs (:class:`LoopConfig`) and the reasons an episode ends."""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.errors import SimError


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
