"""Types shared by every predictor: what goes in, what comes out, and the protocol.

Conventions (also in docs/architecture.md):

- World frame, metres, radians, seconds. Heading 0 points along +x, counter-clockwise.
- History and future are sampled at 2 Hz (``FRAME_DT_S = 0.5``): ``TH = 6`` history frames
  (3 s, the last one is "now") and ``TF = 6`` future frames (0.5 s ... 3.0 s ahead).
- Maneuvers are indexed as in :data:`MANEUVERS`: straight, left, right, stop (``Z = 4``).
- Road-user kinds are indexed as in :data:`KINDS`.
- The ensemble member axis ``K`` is always explicit and always first; a single model has
  ``K = 1``. It is never folded into the agent axis ``N``.

This module imports nothing of predguard's, so predictors run offline on any data.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

MANEUVERS: tuple[str, ...] = ("straight", "left", "right", "stop")
"""Maneuver classes, in index order (Z = 4)."""

KINDS: tuple[str, ...] = ("car", "truck", "bus", "motorcycle", "bicycle", "pedestrian")
"""Road-user kinds, in index order."""

HIST_FEATURES: tuple[str, ...] = ("x_m", "y_m", "heading_rad", "speed_mps")
"""Features of one history frame, in order (F = 4)."""

FRAME_DT_S = 0.5
TH = 6
TF = 6
Z = len(MANEUVERS)
F = len(HIST_FEATURES)
NUM_KINDS = len(KINDS)


class PredictorError(Exception):
    """A user-facing predictor error (bad data directory, mismatched checkpoint, ...).

    The message is one line that says what is wrong and what was expected; the CLI prints it
    and exits with code 2.
    """


@dataclass(frozen=True)
class PredictionInput:
    """The observed past of every agent in one scene, ready for a predictor.

    Attributes:
        hist: ``(N, TH, F)`` float32 history per agent, features :data:`HIST_FEATURES`,
            world frame; frame ``TH - 1`` is the current time. Entries where ``valid`` is
            False are undefined (zero by convention) and must be ignored.
        valid: ``(N, TH)`` bool, True where the agent was observed at that frame. The current
            frame of every agent is valid (agents are listed because they are present now).
        kind: ``(N,)`` int64 index into :data:`KINDS`.
        ids: ``(N,)`` int64 stable agent ids of the world.
        t_s: simulation time of the current frame in seconds.
    """

    hist: np.ndarray
    valid: np.ndarray
    kind: np.ndarray
    ids: np.ndarray
    t_s: float = 0.0

    @property
    def num_agents(self) -> int:
        return int(self.hist.shape[0])

    def validate(self) -> None:
        """Raise ``ValueError`` if shapes or dtypes are inconsistent (for tests and loaders)."""
        n = self.hist.shape[0]
        if self.hist.shape != (n, TH, F):
            raise ValueError(f"hist must be (N, {TH}, {F}), got {self.hist.shape}")
        if self.valid.shape != (n, TH) or self.valid.dtype != np.bool_:
            raise ValueError(
                f"valid must be bool (N, {TH}), got {self.valid.dtype} {self.valid.shape}"
            )
        if self.kind.shape != (n,) or self.ids.shape != (n,):
            raise ValueError("kind and ids must be (N,)")
        if n and (self.kind.min() < 0 or self.kind.max() >= NUM_KINDS):
            raise ValueError(f"kind must index KINDS (0..{NUM_KINDS - 1})")


@dataclass(frozen=True)
class Prediction:
    """Maneuver probabilities and maneuver-conditioned trajectories of every agent.

    Attributes:
        probs: ``(K, N, Z)`` maneuver probabilities per member; rows sum to 1.
        traj: ``(K, N, Z, TF, 2)`` predicted positions in the world frame, metres, for every
            member and every maneuver hypothesis, at 0.5 s ... 3.0 s ahead.
        valid: ``(N,)`` bool, False where the prediction of that agent must not be trusted
            (non-finite input, non-finite output). Detectors give such agents the maximum
            uncertainty; planners treat them conservatively.
        ids: ``(N,)`` int64 agent ids, aligned with the input.
        alpha: optional ``(K, N, Z)`` Dirichlet parameters (evidential models only); then
            ``probs = alpha / alpha.sum(-1)``.
        source: short name of the predictor that made it (for logs and reports).
    """

    probs: np.ndarray
    traj: np.ndarray
    valid: np.ndarray
    ids: np.ndarray
    alpha: np.ndarray | None = None
    source: str = ""
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def num_members(self) -> int:
        return int(self.probs.shape[0])

    @property
    def num_agents(self) -> int:
        return int(self.probs.shape[1])

    def member(self, k: int) -> Prediction:
        """The prediction of member ``k`` alone, with ``K = 1``."""
        alpha = None if self.alpha is None else self.alpha[k : k + 1]
        return Prediction(
            probs=self.probs[k : k + 1],
            traj=self.traj[k : k + 1],
            valid=self.valid,
            ids=self.ids,
            alpha=alpha,
            source=f"{self.source}[{k}]",
        )

    def select(self, index: np.ndarray) -> Prediction:
        """The prediction of a subset of agents (``index`` into the N axis)."""
        alpha = None if self.alpha is None else self.alpha[:, index]
        return Prediction(
            probs=self.probs[:, index],
            traj=self.traj[:, index],
            valid=self.valid[index],
            ids=self.ids[index],
            alpha=alpha,
            source=self.source,
        )

    def validate(self) -> None:
        """Raise ``ValueError`` if shapes are inconsistent (for tests and loaders)."""
        k, n, z = self.probs.shape
        if z != Z:
            raise ValueError(f"probs must be (K, N, {Z}), got {self.probs.shape}")
        if self.traj.shape != (k, n, Z, TF, 2):
            raise ValueError(f"traj must be (K, N, {Z}, {TF}, 2), got {self.traj.shape}")
        if self.valid.shape != (n,) or self.ids.shape != (n,):
            raise ValueError("valid and ids must be (N,)")
        if self.alpha is not None and self.alpha.shape != (k, n, Z):
            raise ValueError(f"alpha must be (K, N, {Z}), got {self.alpha.shape}")


@runtime_checkable
class Predictor(Protocol):
    """Anything that turns a scene's observed past into a :class:`Prediction`."""

    name: str

    def predict(self, inp: PredictionInput) -> Prediction:
        """Predict every agent of ``inp``; ``N`` of the output equals ``N`` of the input."""
        ...
