"""Types shared by every predictor: what goes in, what comes out, and the protocol.

Conventions (also in docs/architecture.md):

- World frame, metres, radians, seconds. Heading 0 points along +x, counter-clockwise.
- History and future are sampled at 2 Hz (``FRAME_DT_S = 0.5``): ``TH = 6`` history frames
  (3 s, the last one is "now") and ``TF = 6`` future frames (0.5 s ... 3.0 s ahead).
- Maneuvers are indexed as in :data:`MANEUVERS`: straight, left, right, stop (``Z = 4``),
  the modes of every shipped model; a :class:`Prediction` may have any number of modes.
- Road-user kinds are indexed as in :data:`KINDS`.
- The ensemble member axis ``K`` is always explicit and always first; a single model has
  ``K = 1``. It is never folded into the agent axis ``N``.

This module imports nothing of predguard's, so predictors run offline on any data.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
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


def rank_names(num_modes: int) -> tuple[str, ...]:
    """``rank_1 ... rank_Z``: the modes of a :meth:`Prediction.rank_aligned` prediction,
    ``rank_1`` every member's most probable one."""
    return tuple(f"rank_{z}" for z in range(1, num_modes + 1))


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
    """Mode probabilities and per-mode trajectories of every agent, per ensemble member.

    A *mode* is one hypothesis of a model: for GRIP+++ one of the four named maneuvers
    (:data:`MANEUVERS`), for a CVAE a latent value, for a lane-graph predictor a cluster of
    sampled trajectories. Scores, planners and the recorder read the general shape; only
    what needs maneuver names (maneuver labels, the oracle policy) asks for
    :attr:`mode_names`.

    Attributes:
        probs: ``(K, N, Z)`` mode probabilities per member; rows sum to 1.
        traj: ``(K, N, Z, T, 2)`` predicted positions in the world frame, metres, for every
            member and mode, at ``FRAME_DT_S, 2 FRAME_DT_S, ..., T FRAME_DT_S`` seconds ahead
            (``T = TF`` for every shipped model).
        valid: ``(N,)`` bool, False where the prediction of that agent must not be trusted
            (non-finite input, non-finite output). Detectors give such agents the maximum
            uncertainty; planners treat them conservatively.
        ids: ``(N,)`` int64 agent ids, aligned with the input.
        alpha: optional ``(K, N, Z)`` Dirichlet parameters (evidential models only); then
            ``probs = alpha / alpha.sum(-1)``.
        source: short name of the predictor that made it (for logs and reports).
        extras: named per-agent arrays a predictor adds (first axis ``K``), kept by
            :meth:`member` and :meth:`select`.
        mode_names: the name of each mode (``len == Z``), :data:`MANEUVERS` by default;
            ``None`` for unnamed modes (latent values, clusters).
        samples: optional ``(K, N, S, T, 2)`` trajectories sampled from each member
            (sampling predictors), world frame, metres; equally weighted draws.
        aligned_modes: whether mode ``z`` is the same hypothesis in every member, so that
            member means per mode (:meth:`mean_probs`, :meth:`top_mode`, :meth:`mean_traj`)
            mean something. Always true for ``K = 1``; ``None`` (the default) means aligned
            when the modes are named. Latent modes or clusters of separately trained
            members are not aligned; clusters fitted to all members' outputs jointly are
            (say ``True``).

    One definition of each derived quantity lives here, and every consumer uses it:
    :meth:`finite_agents` / :meth:`all_finite` / :meth:`usable_agents` (may a consumer use
    this agent's numbers) and :meth:`mean_probs` / :meth:`top_mode` / :meth:`mean_traj` /
    :meth:`top_traj` (the member mean, its most probable mode and that mode's mean path).
    """

    probs: np.ndarray
    traj: np.ndarray
    valid: np.ndarray
    ids: np.ndarray
    alpha: np.ndarray | None = None
    source: str = ""
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    mode_names: tuple[str, ...] | None = MANEUVERS
    samples: np.ndarray | None = None
    aligned_modes: bool | None = None

    @classmethod
    def from_scenes(
        cls, out: dict[str, np.ndarray], inp: PredictionInput, source: str, **fields
    ) -> Prediction:
        """The prediction of a one-scene ``predict_scenes`` output (``probs (K, 1, N, Z)``,
        ``traj (K, 1, N, Z, T, 2)``, ``valid (1, N)``, optional ``alpha (K, 1, N, Z)``) for
        ``inp``'s agents; ``fields`` sets the other attributes (``mode_names``, ...)."""
        alpha = out["alpha"][:, 0] if "alpha" in out else None
        return cls(
            probs=out["probs"][:, 0],
            traj=out["traj"][:, 0],
            valid=out["valid"][0],
            ids=np.asarray(inp.ids),
            alpha=alpha,
            source=source,
            **fields,
        )

    @property
    def num_members(self) -> int:
        return int(self.probs.shape[0])

    @property
    def num_agents(self) -> int:
        return int(self.probs.shape[1])

    @property
    def num_modes(self) -> int:
        return int(self.probs.shape[2])

    @property
    def horizon(self) -> int:
        """``T``, the number of future frames."""
        return int(self.traj.shape[3])

    @property
    def has_maneuvers(self) -> bool:
        """True when the modes are the four named maneuvers of :data:`MANEUVERS`."""
        return self.mode_names == MANEUVERS

    @property
    def modes_aligned(self) -> bool:
        """True when mode ``z`` means the same in every member (see ``aligned_modes``)."""
        if self.num_members == 1:
            return True
        if self.aligned_modes is not None:
            return bool(self.aligned_modes)
        return self.mode_names is not None

    def finite_agents(self) -> np.ndarray:
        """``(N,)`` bool: every number predicted for the agent is finite (``probs``,
        ``traj`` and, when present, ``alpha`` and ``samples``)."""
        arrays = [a for a in (self.probs, self.traj, self.alpha, self.samples) if a is not None]
        with np.errstate(all="ignore"):
            # a finite total has only finite terms (NaN and inf propagate): the common case
            # costs one pass per array; an overflowing total only takes the exact path below
            if all(np.isfinite(a.sum()) for a in arrays):
                return np.ones(self.num_agents, dtype=bool)
        out = np.ones(self.num_agents, dtype=bool)
        for a in arrays:
            out &= np.isfinite(a).all(axis=(0, *range(2, a.ndim)))
        return out

    def all_finite(self) -> bool:
        """True when every predicted number of every agent is finite (:meth:`finite_agents`)."""
        return bool(self.finite_agents().all())

    def usable_agents(self) -> np.ndarray:
        """``(N,)`` bool: the agent is ``valid`` and all its numbers are finite. Consumers
        use only these; the others get the fail-safe treatment (maximum scores, constant
        velocity with a margin in the planners, not drawn)."""
        return np.asarray(self.valid, dtype=bool) & self.finite_agents()

    def _require_aligned(self, what: str) -> None:
        if not self.modes_aligned:
            raise PredictorError(
                f"{what} averages mode z over the {self.num_members} members, but the modes of "
                f"this prediction ({self.source or 'unnamed source'}) are not aligned across "
                f"members (set aligned_modes=True if they are)"
            )

    def mean_probs(self) -> np.ndarray:
        """``(N, Z)`` member-mean mode probabilities.

        Raises:
            PredictorError: the modes are not aligned across members (:attr:`modes_aligned`).
        """
        self._require_aligned("the member-mean probability")
        return self.probs.mean(axis=0)

    def top_mode(self) -> np.ndarray:
        """``(N,)`` int64 index of each agent's most probable mode under :meth:`mean_probs`
        (the first one on ties). Raises as :meth:`mean_probs`."""
        return np.argmax(self.mean_probs(), axis=-1)

    def mean_traj(self) -> np.ndarray:
        """``(N, Z, T, 2)`` member-mean trajectory of every mode, metres (the dtype of
        ``traj``). Raises as :meth:`mean_probs`."""
        self._require_aligned("the member-mean trajectory")
        return self.traj.mean(axis=0)

    def top_traj(self) -> np.ndarray:
        """``(N, T, 2)`` member-mean trajectory of each agent's :meth:`top_mode`, metres."""
        return self.mean_traj()[np.arange(self.num_agents), self.top_mode()]

    def rank_aligned(self) -> Prediction:
        """The same prediction with each member's modes sorted by its own probability
        (descending, the first one on ties), so that mode ``z`` is every member's ``z``-th
        most probable hypothesis: a definition shared by all members, which makes the member
        means defined (``aligned_modes=True``; the modes are named :func:`rank_names`,
        ``rank_1`` the most probable). Its :meth:`top_traj` is the
        mean of each member's own most probable mode, the planners' primary hypothesis for
        unaligned modes (:mod:`sim.planning.hypotheses`), and its :meth:`mean_probs` the
        member mean of the sorted probabilities. An aligned prediction is returned as is
        (its modes already mean one thing)."""
        if self.modes_aligned:
            return self
        order = np.argsort(-self.probs, axis=-1, kind="stable")  # (K, N, Z)

        def by_rank(a: np.ndarray | None) -> np.ndarray | None:
            if a is None:
                return None
            index = order.reshape(order.shape + (1,) * (a.ndim - 3))
            return np.take_along_axis(a, index, axis=2)

        return replace(
            self,
            probs=by_rank(self.probs),
            traj=by_rank(self.traj),
            alpha=by_rank(self.alpha),
            mode_names=rank_names(self.num_modes),
            aligned_modes=True,
        )

    def _take(self, members: slice | None, agents: np.ndarray | slice | None) -> Prediction:
        km = slice(None) if members is None else members
        ag = slice(None) if agents is None else agents

        def cut(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[km][:, ag]

        return Prediction(
            probs=self.probs[km][:, ag],
            traj=self.traj[km][:, ag],
            valid=self.valid[ag],
            ids=self.ids[ag],
            alpha=cut(self.alpha),
            source=self.source if members is None else f"{self.source}[{members.start}]",
            extras={k: v[km][:, ag] for k, v in self.extras.items()},
            mode_names=self.mode_names,
            samples=cut(self.samples),
            aligned_modes=self.aligned_modes,
        )

    def member(self, k: int) -> Prediction:
        """The prediction of member ``k`` alone, with ``K = 1``."""
        return self._take(slice(k, k + 1), None)

    def select(self, index: np.ndarray) -> Prediction:
        """The prediction of a subset of agents (``index`` into the N axis)."""
        return self._take(None, index)

    def validate(self) -> None:
        """Raise ``ValueError`` if shapes are inconsistent (for tests and loaders)."""
        if self.probs.ndim != 3:
            raise ValueError(f"probs must be (K, N, Z), got {self.probs.shape}")
        k, n, z = self.probs.shape
        if self.traj.ndim != 5 or self.traj.shape[:3] != (k, n, z) or self.traj.shape[4] != 2:
            raise ValueError(
                f"traj must be (K, N, Z, T, 2) = ({k}, {n}, {z}, T, 2), got {self.traj.shape}"
            )
        if self.valid.shape != (n,) or self.ids.shape != (n,):
            raise ValueError("valid and ids must be (N,)")
        if self.alpha is not None and self.alpha.shape != (k, n, z):
            raise ValueError(f"alpha must be (K, N, Z) = ({k}, {n}, {z}), got {self.alpha.shape}")
        if self.mode_names is not None and len(self.mode_names) != z:
            raise ValueError(f"mode_names has {len(self.mode_names)} names for Z = {z} modes")
        if self.samples is not None and (
            self.samples.ndim != 5
            or self.samples.shape[:2] != (k, n)
            or self.samples.shape[3:] != self.traj.shape[3:]
        ):
            raise ValueError(
                f"samples must be (K, N, S, T, 2) = ({k}, {n}, S, {self.horizon}, 2), got "
                f"{self.samples.shape}"
            )


@runtime_checkable
class Predictor(Protocol):
    """Anything that turns a scene's observed past into a :class:`Prediction`.

    Every predictor of this package also has ``inference: str``, what its predictions ran on
    (``native/<vector ISA>-vw<floats per vector>/<compiler>-<version>``, ``torch/<version>``,
    ``numpy/<version>``), for manifests and results to record; it is not required here.
    """

    name: str

    def predict(self, inp: PredictionInput) -> Prediction:
        """Predict every agent of ``inp``; ``N`` of the output equals ``N`` of the input."""
        ...
