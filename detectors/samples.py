"""Per-sample predictions and ground truth of one data set, ready for offline evaluation.

A *sample* is one target agent (``SceneWindows.target``: full future and a maneuver label)
in one scene window. :func:`collect_samples` runs predictors scene by scene and stacks the
target agents of every scene along the agent axis, so one :class:`Prediction` with
``N = M`` samples holds a whole data set and every score is computed in one vectorised call.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from detectors.base import DetectorError
from predictors.base import TF, Prediction, PredictionInput, Z
from predictors.data.dataset import SceneWindows

PredictFn = Callable[[PredictionInput], Prediction]


@dataclass(frozen=True)
class EvalSet:
    """One data set's predictions and truth, M samples.

    Attributes:
        name: data set name for tables (e.g. the directory name).
        ensemble: ``K > 1`` members (probs ``(K, M, Z)``, traj ``(K, M, Z, TF, 2)``).
        edl: optional evidential prediction with ``alpha`` (usually ``K = 1``).
        label: ``(M,)`` int true maneuver in ``0 .. Z - 1``.
        future: ``(M, TF, 2)`` true future positions, metres, world frame.
    """

    name: str
    ensemble: Prediction
    label: np.ndarray
    future: np.ndarray
    edl: Prediction | None = None

    @property
    def num_samples(self) -> int:
        return int(self.label.shape[0])

    def validate(self) -> None:
        """Raise :class:`DetectorError` with one line on inconsistent shapes or labels."""
        m = self.num_samples
        preds = [("ensemble", self.ensemble)]
        if self.edl is not None:
            preds.append(("edl", self.edl))
        for what, pred in preds:
            try:
                pred.validate()
            except ValueError as exc:
                raise DetectorError(f"data set {self.name}: {what} prediction: {exc}") from None
            if pred.num_agents != m:
                raise DetectorError(
                    f"data set {self.name}: {what} prediction has {pred.num_agents} samples, "
                    f"the labels {m}"
                )
        if self.edl is not None and self.edl.alpha is None:
            raise DetectorError(f"data set {self.name}: the EDL prediction has no alpha")
        if self.future.shape != (m, TF, 2):
            raise DetectorError(
                f"data set {self.name}: future must be ({m}, {TF}, 2), got {self.future.shape}"
            )
        if m == 0:
            raise DetectorError(f"data set {self.name} has no target samples")
        if self.label.min() < 0 or self.label.max() >= Z:
            raise DetectorError(f"data set {self.name}: labels must be in 0..{Z - 1}")


def stack_predictions(parts: Sequence[Prediction]) -> Prediction:
    """Concatenate predictions along the agent axis (same K and alpha presence)."""
    if not parts:
        raise DetectorError("no predictions to stack")
    ks = {p.num_members for p in parts}
    if len(ks) != 1:
        raise DetectorError(f"predictions have different member counts {sorted(ks)}")
    has_alpha = {p.alpha is not None for p in parts}
    if len(has_alpha) != 1:
        raise DetectorError("some predictions have EDL alpha and some do not")
    alpha = np.concatenate([p.alpha for p in parts], axis=1) if True in has_alpha else None
    return Prediction(
        probs=np.concatenate([p.probs for p in parts], axis=1),
        traj=np.concatenate([p.traj for p in parts], axis=1),
        valid=np.concatenate([p.valid for p in parts]),
        ids=np.concatenate([p.ids for p in parts]),
        alpha=alpha,
        source=parts[0].source,
        mode_names=parts[0].mode_names,
    )


def collect_samples(
    name: str,
    windows: SceneWindows,
    ensemble: PredictFn,
    edl: PredictFn | None = None,
    progress: bool = False,
) -> EvalSet:
    """Run the predictor(s) on every scene window and keep the target agents.

    Args:
        name: data set name.
        windows: the data set (``load_dataset(dir)[0]``).
        ensemble: ``Predictor.predict`` of the deep ensemble (``K > 1``).
        edl: optional ``Predictor.predict`` of the evidential model.
        progress: show a progress bar over scenes (stderr).
    """
    try:
        windows.validate()
    except ValueError as exc:
        raise DetectorError(f"data set {name}: {exc}") from None
    scenes = range(windows.num_scenes)
    if progress:
        from tqdm import tqdm

        scenes = tqdm(scenes, desc=f"predict {name}", unit="scene", leave=False)
    ens_parts, edl_parts, labels, futures = [], [], [], []
    for i in scenes:
        real = windows.agent_mask[i]
        targets = np.flatnonzero(windows.target[i, real])
        if targets.size == 0:
            continue
        inp = windows.scene(i)
        ens_parts.append(ensemble(inp).select(targets))
        if edl is not None:
            edl_parts.append(edl(inp).select(targets))
        labels.append(windows.label[i, real][targets])
        futures.append(windows.future[i, real][targets])
    if not labels:
        raise DetectorError(f"data set {name} has no target samples")
    out = EvalSet(
        name=name,
        ensemble=stack_predictions(ens_parts),
        label=np.concatenate(labels).astype(np.int64),
        future=np.concatenate(futures).astype(np.float64),
        edl=stack_predictions(edl_parts) if edl is not None else None,
    )
    out.validate()
    return out


def check_compatible(sets: Sequence[EvalSet]) -> None:
    """One :class:`DetectorError` line if data sets cannot be compared (members, EDL, shapes)."""
    if not sets:
        raise DetectorError("no data sets to evaluate")
    first = sets[0]
    for s in sets:
        s.validate()
        if s.ensemble.num_members != first.ensemble.num_members:
            raise DetectorError(
                f"data set {s.name} has K={s.ensemble.num_members} ensemble members, "
                f"{first.name} has K={first.ensemble.num_members}; evaluate one model at a time"
            )
        if (s.edl is None) != (first.edl is None):
            raise DetectorError(f"data set {s.name} and {first.name} differ in having EDL output")


def samples_from_predictions(
    name: str,
    windows: SceneWindows,
    ensemble: Prediction,
    index: np.ndarray,
    edl: Prediction | None = None,
) -> EvalSet:
    """An :class:`EvalSet` from predictions already made for the target samples of ``windows``.

    Args:
        ensemble / edl: predictions with ``N = M`` samples, aligned with ``index``.
        index: ``(M, 2)`` int (scene, agent slot) of each sample in ``windows`` (as returned by
            a batched inference over the windows' ``target & agent_mask``).
    """
    index = np.asarray(index, dtype=np.int64)
    if index.ndim != 2 or index.shape[1] != 2:
        raise DetectorError(f"data set {name}: index must be (M, 2), got {index.shape}")
    s, a = index[:, 0], index[:, 1]
    out = EvalSet(
        name=name,
        ensemble=ensemble,
        label=windows.label[s, a].astype(np.int64),
        future=windows.future[s, a].astype(np.float64),
        edl=edl,
    )
    out.validate()
    return out
