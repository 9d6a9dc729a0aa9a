"""The score registry: what a score is (:class:`ScoreSpec`), what it needs, and lookup.

The scores themselves are defined and registered in :mod:`detectors.scores`.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from detectors.base import DetectorError
from predictors.base import Prediction

ScoreFn = Callable[[Prediction, "np.ndarray | None"], np.ndarray]


class Needs(enum.Flag):
    """What a score consumes; the detector checks these against a prediction."""

    NOTHING = 0
    ENSEMBLE = enum.auto()
    """More than one member (K > 1)."""
    ALPHA = enum.auto()
    """EDL Dirichlet parameters ``pred.alpha``."""
    TRAJECTORIES = enum.auto()
    """The maneuver-conditioned trajectories ``pred.traj``."""
    TRUE_MANEUVER = enum.auto()
    """Has an offline variant that uses the true maneuver when it is given."""


class Stage(enum.Enum):
    """The prediction stage whose failures a score is designed to detect."""

    MANEUVER = "maneuver"
    TRAJECTORY = "trajectory"


@dataclass(frozen=True)
class ScoreSpec:
    """A registered score: its function, what it needs and its fail-safe maximum."""

    name: str
    fn: ScoreFn
    needs: Needs
    max_value: float
    stage: Stage
    description: str

    def applicable(self, pred: Prediction) -> bool:
        """True when ``pred`` carries what this score needs."""
        if Needs.ENSEMBLE in self.needs and pred.num_members < 2:
            return False
        return not (Needs.ALPHA in self.needs and pred.alpha is None)

    def compute(
        self,
        pred: Prediction,
        true_maneuver: np.ndarray | None = None,
        ok: np.ndarray | None = None,
    ) -> np.ndarray:
        """The score of every agent, ``(N,)`` float64, finite, at most :attr:`max_value`.

        Args:
            pred: the prediction to score (shapes as in :class:`Prediction`).
            true_maneuver: optional ``(N,)`` int maneuver index per agent, ``-1`` unknown.
            ok: optional ``(N,)`` bool from :func:`agents_ok` (pass it to share the check
                between scores); agents where it is False get :attr:`max_value`.
        """
        if ok is None:
            ok = agents_ok(pred)
        with np.errstate(all="ignore"):
            values = np.asarray(self.fn(pred, true_maneuver), dtype=np.float64)
            # fmin maps NaN and values above the cap (incl. +inf) to the fail-safe maximum
            values = np.fmin(values, self.max_value)
        if not ok.all():
            values[~ok] = self.max_value
        return values


REGISTRY: dict[str, ScoreSpec] = {}


def register(spec: ScoreSpec) -> ScoreSpec:
    """Add ``spec`` to :data:`REGISTRY`; a duplicate name is a :class:`DetectorError`."""
    if spec.name in REGISTRY:
        raise DetectorError(f"score {spec.name!r} is already registered")
    REGISTRY[spec.name] = spec
    return spec


def score_names() -> tuple[str, ...]:
    """Every registered score name, in registration order."""
    return tuple(REGISTRY)


def get_score(name: str) -> ScoreSpec:
    """The spec of score ``name``, or one line listing the registered names."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise DetectorError(
            f"unknown score {name!r}; registered scores: {', '.join(REGISTRY)}"
        ) from None


def agents_ok(pred: Prediction) -> np.ndarray:
    """``(N,)`` bool: the agent is valid and all of its predicted numbers are finite."""
    k, n = pred.probs.shape[:2]
    with np.errstate(all="ignore"):
        # a sum is finite only if every term is (NaN and inf propagate; overflow is unsafe too)
        traj_sum = pred.traj.reshape(k, n, -1 if n else 0).sum(axis=2).sum(axis=0)
        total = pred.probs.sum(axis=(0, 2)) + traj_sum
        if pred.alpha is not None:
            total = total + pred.alpha.sum(axis=(0, 2))
    return np.isfinite(total) & np.asarray(pred.valid, dtype=bool)
