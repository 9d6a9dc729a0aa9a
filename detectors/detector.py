"""The failure detector: every applicable uncertainty score, per agent, every step, plus alarms.

Fail safe: an agent whose prediction is invalid (``pred.valid`` False) or holds a non-finite
number gets each score's maximum uncertainty, so scores are never NaN and such an agent always
raises an alarm.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from detectors.base import DetectorError, Scores
from detectors.calibration import Calibration
from detectors.scores import REGISTRY, agents_ok, get_score, sharing
from predictors.base import Prediction


class FailureDetector:
    """Scores predictions and raises alarms at calibrated thresholds.

    Args:
        score_names: the scores to compute; ``None`` means every registered score that the
            scored prediction supports (see :meth:`ScoreSpec.applicable`). An unknown name is
            a :class:`DetectorError` that lists the registered names.
        calibration: thresholds for :meth:`alarms` (from :func:`detectors.calibration.calibrate`
            or :func:`detectors.calibration.load_calibration`); scoring works without it.
    """

    def __init__(
        self, score_names: Sequence[str] | None = None, calibration: Calibration | None = None
    ) -> None:
        self.score_names: tuple[str, ...] | None = None
        if score_names is not None:
            self.score_names = tuple(get_score(name).name for name in score_names)
        self.calibration = calibration
        if calibration is not None and self.score_names is not None:
            missing = [n for n in self.score_names if n not in calibration.thresholds]
            if missing:
                raise DetectorError(
                    f"the calibration has no threshold for {', '.join(missing)}; it covers "
                    f"{', '.join(calibration.thresholds)}"
                )

    def applicable(self, prediction: Prediction) -> tuple[str, ...]:
        """The names this detector computes for ``prediction``, in registry order.

        Raises:
            DetectorError: a requested score needs something ``prediction`` lacks.
        """
        if self.score_names is None:
            return tuple(n for n, spec in REGISTRY.items() if spec.applicable(prediction))
        for name in self.score_names:
            _check_applicable(name, prediction)
        return self.score_names

    def score(
        self,
        prediction: Prediction,
        true_maneuver: np.ndarray | None = None,
        names: Sequence[str] | None = None,
    ) -> Scores:
        """Every applicable score of every agent (or only ``names``).

        Each agent's scores depend on that agent's prediction alone, so scoring the agents of
        many steps concatenated along the agent axis gives the same values, bit for bit, as
        scoring each step (the closed loop's online detection batches them that way).

        Args:
            prediction: shapes as in :class:`~predictors.base.Prediction`.
            true_maneuver: optional ``(N,)`` true maneuver index (``-1`` unknown) for the
                offline variants (``APE_z``, ``FPE_z``); at run time leave it ``None``.
            names: compute only these scores (the closed loop: the one a gated policy
                watches); ``None`` means :meth:`applicable`.

        Returns:
            :class:`Scores` aligned with ``prediction.ids``; every value finite.

        Raises:
            DetectorError: a malformed prediction, an unknown score, or one that needs
                something ``prediction`` lacks.
        """
        try:
            prediction.validate()
        except ValueError as exc:
            raise DetectorError(f"malformed prediction: {exc}") from None
        if names is None:
            names = self.applicable(prediction)
        else:
            names = tuple(get_score(name).name for name in names)
            for name in names:
                _check_applicable(name, prediction)
        if not names:
            return Scores(ids=prediction.ids, values={})
        ok = agents_ok(prediction)
        with sharing(prediction, true_maneuver):
            values = {n: REGISTRY[n].compute(prediction, true_maneuver, ok) for n in names}
        return Scores(ids=prediction.ids, values=values)

    def alarms(self, scores: Scores | Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``name -> (N,) bool``: the score exceeds its calibrated threshold.

        Only scores with a threshold are returned. A score at its fail-safe maximum always
        alarms, even if the threshold happens to equal that maximum.

        Raises:
            DetectorError: no calibration, or none of the scores has a threshold.
        """
        if self.calibration is None:
            raise DetectorError(
                "this FailureDetector has no calibration; load one with load_calibration(dir)"
            )
        values = scores.values if isinstance(scores, Scores) else scores
        thresholds = self.calibration.thresholds
        out = {}
        for name, v in values.items():
            if name in thresholds:
                v = np.asarray(v, dtype=np.float64)
                out[name] = (v > thresholds[name]) | (v >= REGISTRY[name].max_value)
        if not out:
            raise DetectorError(
                f"none of the scores ({', '.join(values)}) has a calibrated threshold; the "
                f"calibration covers {', '.join(thresholds)}"
            )
        return out


def _check_applicable(name: str, prediction: Prediction) -> None:
    spec = REGISTRY[name]
    if not spec.applicable(prediction):
        raise DetectorError(
            f"score {name!r} needs {spec.needs!r}; the prediction has "
            f"K={prediction.num_members} members and "
            f"{'no ' if prediction.alpha is None else ''}EDL alpha"
        )
