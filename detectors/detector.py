"""The failure detector: every applicable uncertainty score, per agent, every step, plus alarms.

Fail safe: an agent whose prediction is invalid (``pred.valid`` False) or holds a non-finite
number gets each score's maximum uncertainty, so scores are never NaN and such an agent always
raises an alarm.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from detectors.base import DetectorError, Scores
from detectors.calibration import Calibration
from detectors.registry import resolve_true_mode
from detectors.scores import REGISTRY, get_score, sharing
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
        *,
        true_mode: np.ndarray | None = None,
    ) -> Scores:
        """Every applicable score of every agent (or only ``names``).

        Each agent's scores depend on that agent's prediction alone, so scoring the agents of
        many steps concatenated along the agent axis gives the same values, bit for bit, as
        scoring each step (the closed loop's online detection batches them that way).

        Args:
            prediction: shapes as in :class:`~predictors.base.Prediction`.
            true_maneuver: optional ``(N,)`` true maneuver index (``-1`` unknown) for the
                offline variants (``APE_z``, ``FPE_z``) of a prediction with the named
                maneuvers; at run time leave it ``None``.
            names: compute only these scores (the closed loop: the one a gated policy
                watches); ``None`` means :meth:`applicable`.
            true_mode: the same for any modes: ``(N,)`` index into the prediction's own
                modes (``-1`` unknown), e.g. the latent mode or cluster nearest the truth.

        Returns:
            :class:`Scores` aligned with ``prediction.ids``, with each score's fail-safe
            maximum for this prediction's mode count in ``maxima``; every value finite.

        Raises:
            DetectorError: a malformed prediction, an unknown score, one that needs
                something ``prediction`` lacks, both true indices, or ``true_maneuver``
                for a prediction without the named maneuvers.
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
        tm = resolve_true_mode(prediction, true_maneuver, true_mode)
        if not names:
            return Scores(ids=prediction.ids, values={})
        ok = prediction.usable_agents()
        z = prediction.num_modes
        with sharing(prediction, tm):
            values = {n: REGISTRY[n].compute(prediction, ok=ok, true_mode=tm) for n in names}
        maxima = {n: REGISTRY[n].maximum(z) for n in names}
        return Scores(ids=prediction.ids, values=values, maxima=maxima)

    def alarms(self, scores: Scores) -> dict[str, np.ndarray]:
        """``name -> (N,) bool``: the score exceeds its calibrated threshold.

        Only scores with a threshold are returned. A score at its fail-safe maximum
        (``scores.maxima``) always alarms, even if the threshold happens to equal that
        maximum.

        Raises:
            DetectorError: no calibration, or none of the scores has a threshold.
        """
        if self.calibration is None:
            raise DetectorError(
                "this FailureDetector has no calibration; load one with load_calibration(dir)"
            )
        values = scores.values
        thresholds = self.calibration.thresholds
        out = {}
        for name, v in values.items():
            if name in thresholds:
                v = np.asarray(v, dtype=np.float64)
                out[name] = v > thresholds[name]
                if name in scores.maxima:
                    out[name] |= v >= scores.maxima[name]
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
            f"K={prediction.num_members} members, Z={prediction.num_modes} "
            f"{'' if prediction.modes_aligned else 'un'}aligned modes, "
            f"{'no ' if prediction.alpha is None else ''}EDL alpha and "
            f"{'no ' if prediction.samples is None else ''}samples"
        )
