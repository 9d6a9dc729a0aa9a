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
from predictors.base import Prediction, PredictionInput
from predictors.data.dataset import SceneWindows

PredictFn = Callable[[PredictionInput], Prediction]


@dataclass(frozen=True)
class EvalSet:
    """One data set's predictions and truth, M samples.

    Attributes:
        name: data set name for tables (e.g. the directory name).
        ensemble: ``K > 1`` members (probs ``(K, M, Z)``, traj ``(K, M, Z, T, 2)``) over the
            named maneuvers (the labels index them).
        edl: optional evidential prediction with ``alpha`` (usually ``K = 1``).
        label: ``(M,)`` int true maneuver in ``0 .. Z - 1``.
        future: ``(M, T, 2)`` true future positions, metres, world frame.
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
            if not pred.has_maneuvers:
                raise DetectorError(
                    f"data set {self.name}: the maneuver labels need a prediction of the named "
                    f"maneuvers; the {what} prediction has {pred.num_modes} other modes"
                )
        if self.edl is not None and self.edl.alpha is None:
            raise DetectorError(f"data set {self.name}: the EDL prediction has no alpha")
        t = self.ensemble.horizon
        if self.future.shape != (m, t, 2):
            raise DetectorError(
                f"data set {self.name}: future must be ({m}, {t}, 2), got {self.future.shape}"
            )
        if m == 0:
            raise DetectorError(f"data set {self.name} has no target samples")
        z = self.ensemble.num_modes
        if self.label.min() < 0 or self.label.max() >= z:
            raise DetectorError(f"data set {self.name}: labels must be in 0..{z - 1}")


def stack_predictions(parts: Sequence[Prediction]) -> Prediction:
    """Concatenate predictions along the agent axis.

    The parts must agree on everything but the agents: member count, mode names and
    alignment, horizon, alpha and samples presence (and sample count); the first part's
    ``source`` is kept, ``extras`` are dropped.

    Raises:
        DetectorError: no parts, or parts that disagree (one line saying on what).
    """
    if not parts:
        raise DetectorError("no predictions to stack")
    first = parts[0]
    checks = (
        ("member counts", lambda p: p.num_members),
        ("mode counts", lambda p: p.num_modes),
        ("mode names", lambda p: p.mode_names),
        ("mode alignments", lambda p: p.aligned_modes),
        ("horizons", lambda p: p.horizon),
        ("EDL alpha presence", lambda p: p.alpha is not None),
        ("sample counts", lambda p: None if p.samples is None else p.samples.shape[2]),
    )
    for what, key in checks:
        seen = {key(p) for p in parts}
        if len(seen) != 1:
            raise DetectorError(
                f"predictions to stack have different {what}: {sorted(map(str, seen))}"
            )

    def cat(get) -> np.ndarray | None:
        return None if get(first) is None else np.concatenate([get(p) for p in parts], axis=1)

    return Prediction(
        probs=np.concatenate([p.probs for p in parts], axis=1),
        traj=np.concatenate([p.traj for p in parts], axis=1),
        valid=np.concatenate([p.valid for p in parts]),
        ids=np.concatenate([p.ids for p in parts]),
        alpha=cat(lambda p: p.alpha),
        source=first.source,
        mode_names=first.mode_names,
        samples=cat(lambda p: p.samples),
        aligned_modes=first.aligned_modes,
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
