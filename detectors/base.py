"""Types of the failure detector: uncertainty scores per agent.

Imports only :mod:`predictors.base` of predguard, so detectors run offline on any data.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np


class DetectorError(Exception):
    """A user-facing detector error (unknown score, missing calibration, bad data ...).

    The message is one line; the CLI prints it and exits with code 2.
    """


@dataclass(frozen=True)
class Scores:
    """Every uncertainty score of every agent at one step.

    Attributes:
        ids: ``(N,)`` int64 agent ids, aligned with the prediction scored.
        values: score name (as in the paper: ``TE``, ``DE``, ``MI``, ``NMaP``, ``u``,
            ``APE_z``, ``FPE_z``, ...) -> ``(N,)`` float64; higher means more uncertain.
            Always finite: invalid predictions get the score's maximum (fail safe).
        maxima: score name -> its fail-safe maximum for the prediction scored (some depend
            on its mode count, e.g. ``TE``'s is ``ln Z``); filled by
            :meth:`~detectors.detector.FailureDetector.score`, may be empty elsewhere.
    """

    ids: np.ndarray
    values: Mapping[str, np.ndarray]
    maxima: Mapping[str, float] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.values[name]

    def __contains__(self, name: object) -> bool:
        return name in self.values

    def __iter__(self) -> Iterator[str]:
        return iter(self.values)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.values)

    @property
    def num_agents(self) -> int:
        return int(self.ids.shape[0])
