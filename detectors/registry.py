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
    """The mode-conditioned trajectories ``pred.traj``."""
    TRUE_MANEUVER = enum.auto()
    """Has an offline variant that uses the true mode when it is given."""
    ALIGNED_MODES = enum.auto()
    """Combines mode ``z`` across members (``pred.modes_aligned``)."""
    SAMPLES = enum.auto()
    """Sampled trajectories ``pred.samples``."""


class Stage(enum.Enum):
    """The prediction stage whose failures a score is designed to detect."""

    MANEUVER = "maneuver"
    TRAJECTORY = "trajectory"


@dataclass(frozen=True)
class ScoreSpec:
    """A registered score: its function, what it needs and its fail-safe maximum.

    Attributes:
        max_value: the fail-safe maximum, a number or a function of the prediction's mode
            count ``Z`` (``ln Z`` for the entropies, ``-1 / Z`` for NMaP); read it with
            :meth:`maximum`.
    """

    name: str
    fn: ScoreFn
    needs: Needs
    max_value: float | Callable[[int], float]
    stage: Stage
    description: str

    def maximum(self, num_modes: int) -> float:
        """The fail-safe maximum for a prediction with ``num_modes`` modes."""
        if callable(self.max_value):
            return float(self.max_value(num_modes))
        return float(self.max_value)

    def applicable(self, pred: Prediction) -> bool:
        """True when ``pred`` carries what this score needs."""
        if Needs.ENSEMBLE in self.needs and pred.num_members < 2:
            return False
        if Needs.ALIGNED_MODES in self.needs and not pred.modes_aligned:
            return False
        if Needs.SAMPLES in self.needs and pred.samples is None:
            return False
        return not (Needs.ALPHA in self.needs and pred.alpha is None)

    def compute(
        self,
        pred: Prediction,
        true_maneuver: np.ndarray | None = None,
        ok: np.ndarray | None = None,
        *,
        true_mode: np.ndarray | None = None,
    ) -> np.ndarray:
        """The score of every agent, ``(N,)`` float64, finite, at most :meth:`maximum`.

        Args:
            pred: the prediction to score (shapes as in :class:`Prediction`).
            true_maneuver: optional ``(N,)`` int maneuver index per agent, ``-1`` unknown;
                only for predictions with named maneuvers (``pred.has_maneuvers``).
            ok: optional ``(N,)`` bool from ``pred.usable_agents()`` (pass it to share the
                check between scores); agents where it is False get the maximum.
            true_mode: optional ``(N,)`` int index of the true mode (any modes), ``-1``
                unknown; give at most one of ``true_maneuver`` and ``true_mode``.

        Raises:
            DetectorError: as :func:`resolve_true_mode`.
        """
        tm = resolve_true_mode(pred, true_maneuver, true_mode)
        if ok is None:
            ok = pred.usable_agents()
        top = self.maximum(pred.num_modes)
        with np.errstate(all="ignore"):
            values = np.asarray(self.fn(pred, tm), dtype=np.float64)
            # fmin maps NaN and values above the cap (incl. +inf) to the fail-safe maximum
            values = np.fmin(values, top)
        if not ok.all():
            values[~ok] = top
        return values


def resolve_true_mode(
    pred: Prediction, true_maneuver: np.ndarray | None, true_mode: np.ndarray | None
) -> np.ndarray | None:
    """The ``(N,)`` true mode index of the offline scores (the same array object as given).

    A maneuver label indexes :data:`~predictors.base.MANEUVERS`, so ``true_maneuver`` is
    refused for a prediction whose modes are not those maneuvers (a maneuver label is no
    latent mode or cluster); ``true_mode`` indexes the prediction's own modes.

    Raises:
        DetectorError: both given, or ``true_maneuver`` for unnamed / other modes.
    """
    if true_maneuver is None:
        return true_mode
    if true_mode is not None:
        raise DetectorError("give true_maneuver or true_mode, not both")
    if not pred.has_maneuvers:
        raise DetectorError(
            f"true_maneuver indexes the named maneuvers, but this prediction has "
            f"{pred.num_modes} {'unnamed' if pred.mode_names is None else 'other'} modes; "
            f"pass the true mode index as true_mode"
        )
    return true_maneuver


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
