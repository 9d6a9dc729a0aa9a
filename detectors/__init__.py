"""Failure detection for motion prediction (paper sections III-D and IV).

- :mod:`detectors.scores`: the registry of named uncertainty scores.
- :mod:`detectors.detector`: :class:`FailureDetector` (scores every step, fail safe; alarms).
- :mod:`detectors.calibration`: thresholds at a target false-alarm rate, ``calibration.json``.
- :mod:`detectors.evaluation`: AUROC, cut-off curves, AUCOC, IS, AURC, trajectory errors.
- :mod:`detectors.samples`, :mod:`detectors.report`, :mod:`detectors.report_io`,
  :mod:`detectors.figures`: the offline evaluation report (``predguard evaluate``).
"""

from detectors.base import DetectorError, Scores
from detectors.calibration import Calibration, calibrate, load_calibration
from detectors.detector import FailureDetector
from detectors.scores import REGISTRY, Needs, ScoreSpec, get_score, score_names

__all__ = [
    "REGISTRY",
    "Calibration",
    "DetectorError",
    "FailureDetector",
    "Needs",
    "ScoreSpec",
    "Scores",
    "calibrate",
    "get_score",
    "load_calibration",
    "score_names",
]
