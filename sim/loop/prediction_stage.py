"""Predicting and scoring at one step of the loop: the predictor on the history window of the
agents near the ego, the policy's scores, the gate's relevance, and the prediction kept for
the online detection's batched scoring.

A predictor exception or non-finite output is a *fault*: an event, no prediction that step
(the policy then falls back, ``"fault"``), the run goes on. The online detection judges
predicted maneuvers against the realized ones, so it is switched off (with an event) at the
first prediction of unnamed modes (latent samples, clusters).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from detectors.base import Scores
from detectors.detector import FailureDetector
from predictors.base import Prediction, Predictor
from sim.gating.gate import relevant_agents
from sim.geometry.route import Route
from sim.metrics.online_detection import OnlineDetection
from sim.perception.history import HistoryBuffer
from sim.types import Snapshot


class PredictionStage:
    """The ``predict`` and ``detect`` stages of the loop, and their last outputs.

    Args:
        detector: scores the predictions.
        online: the online detection the predictions are added to (``None``: off).
        step_scores: the scores computed every step (``None``: every applicable one).
        tracking: the observation is the tracker's (the online detection then judges each
            prediction under the world ids of the agents the tracks follow).
        max_agents: agents given to the predictor (the closest to the ego).
        predict_radius_m: only agents within this distance of the ego are predicted
            (``None``: all observed agents, up to ``max_agents``).
        timings: the loop's stage timings, seconds; ``predict`` and ``detect`` are added to.
        event: logs ``(t_s, level, text)`` (faults, the online detection switched off).
    """

    def __init__(
        self,
        detector: FailureDetector,
        online: OnlineDetection | None,
        step_scores: tuple[str, ...] | None,
        *,
        tracking: bool,
        max_agents: int,
        predict_radius_m: float | None,
        timings: dict[str, float],
        event: Callable[[float, str, str], None],
    ) -> None:
        self.detector = detector
        self.online = online
        self.step_scores = step_scores
        self.tracking = tracking
        self.max_agents = max_agents
        self.predict_radius_m = predict_radius_m
        self.timings = timings
        self._event = event
        self.prediction: Prediction | None = None
        """The last prediction (``None``: none, or a fault)."""
        self.scores: Scores | None = None
        self.relevant: np.ndarray | None = None
        """``(N,)`` bool over the prediction's agents: the gate's relevance."""

    def update(
        self,
        predictor: Predictor,
        obs: Snapshot,
        truth_ids: np.ndarray,
        route: Route | None,
        hist: HistoryBuffer,
    ) -> bool:
        """Predict and score the observed snapshot ``obs`` (nothing without an ego or a route:
        the last outputs are cleared either way). ``truth_ids (N,)``: the world id behind each
        row of ``obs``; ``hist``: the history the window is cut from.

        Returns:
            Whether the predictor faulted.
        """
        timings = self.timings
        fault = False
        self.prediction, self.scores, self.relevant = None, None, None
        if not (obs.has_ego and route is not None):
            return fault
        tic = time.perf_counter()
        ids = None
        if self.predict_radius_m is not None:
            d_ego = np.hypot(*(obs.xy - obs.xy[obs.ego]).T)
            ids = obs.ids[d_ego <= self.predict_radius_m]
        inp = hist.window(obs, agent_ids=ids, max_agents=self.max_agents)
        try:
            out = predictor.predict(inp)
            if not out.all_finite():
                raise ValueError("non-finite prediction")
            self.prediction = out
        except Exception as exc:  # a faulty predictor must not end the run
            fault = True
            self._event(obs.t_s, "WARN", f"predictor fault: {type(exc).__name__}: {exc}")
        timings["predict"] += time.perf_counter() - tic
        if self.prediction is not None:
            tic = time.perf_counter()
            pred = self.prediction
            self.scores = self.detector.score(pred, names=self.step_scores)
            self.relevant = relevant_agents(obs, route, pred)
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
                full = self.scores if self.step_scores is None else None
                judged = pred
                if self.tracking:  # judged against the agents it tracked
                    judged = replace(pred, ids=truth_ids_for(obs, truth_ids, pred.ids))
                self.online.add(obs.t_s, judged, full, self.relevant)
            timings["detect"] += time.perf_counter() - tic
        return fault


def truth_ids_for(observed: Snapshot, truth_ids: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """``(len(ids),)`` the world id behind each of ``ids`` (rows of ``observed``), given
    ``truth_ids (N,)``, the world id behind each row of ``observed``."""
    order = observed.ids.argsort()
    pos = np.minimum(observed.ids[order].searchsorted(ids), order.size - 1)
    return np.asarray(truth_ids)[order[pos]].astype(np.int64)
