"""What one step of the loop shows its drivers: the :class:`StepView` a stepper returns and
the :class:`StepSink` protocol a driver may plug in to see every step."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from detectors.base import Scores
from predictors.base import Prediction
from sim.planning.planner import PlanResult
from sim.types import GateDecision, RoadMap, Snapshot


class StepSink(Protocol):
    """Sees every step of an episode (``collect`` cuts its scene windows from it).

    ``begin`` is called once after the world's reset with the road map and the step (s),
    ``step`` once per step with the ground truth and the observed snapshot of that step
    (the sensing model's output, as the predictor and the planners saw it), after the
    step's plan. A sink must not modify either snapshot.
    """

    def begin(self, road_map: RoadMap, dt_s: float) -> None: ...

    def step(self, truth: Snapshot, observed: Snapshot) -> None: ...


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
            commanded next unless :meth:`~sim.loop.closed_loop.ClosedLoop.step` is given
            another command.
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
