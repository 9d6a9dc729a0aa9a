"""Alarm thresholds per score, calibrated on in-distribution data at a target false-alarm rate.

Definition: the threshold of a score is the ``(1 - rate)`` quantile of that score over *all*
in-distribution validation samples (``numpy.quantile(..., method="higher")``, so at most
``rate`` of the calibration samples lie strictly above it), and an alarm is ``score >
threshold``. "False alarm" therefore means an alarm on an in-distribution sample, whether the
prediction was right or wrong. We chose all samples rather than only correctly predicted ones
because (a) at run time the detector cannot tell which predictions are correct, so the rate
that matters for how often the planner falls back under nominal conditions is the rate over
all ID samples; (b) it needs no notion of "correct", which trajectory scores do not have; and
(c) it does not depend on the classifier's accuracy, so ensemble and EDL thresholds mean the
same thing. Thresholds are calibrated on the online variants (no true maneuver), as they are
used at run time.

The file ``calibration.json`` lives next to the weights it belongs to and records the target
rate, the sample count, the score list and a hash of the weight files (:func:`weights_hash`).

Gate thresholds (optional ``gate`` section, :class:`GateCalibration`): the per-agent thresholds
above fix the false-alarm rate *per agent*, but a gate that falls back when *any* of ~10
relevant agents alarms then alarms on most steps. ``predguard calibrate-gate`` therefore
calibrates the gate's own statistic, the per-step maximum of a score over the relevant agents,
in in-distribution closed-loop episodes (:mod:`sim.experiments.gate_calibration`), and stores those
thresholds here next to the per-agent ones. :meth:`Calibration.policy_thresholds` is what a
gated policy uses: the gate threshold of a score when there is one, else its per-agent one.
The gate section also holds the ``task:SCORE`` statistics (the score over the task-relevant
agents, :mod:`sim.gating.task`). Two methods fill it: ``quantile`` (the default: a target
fraction of alarmed steps) and ``conformal`` (a finite-sample bound on false alarms or misses,
:mod:`sim.experiments.gate_conformal`, with the rates achieved on held-out rollouts).
A file without a ``gate`` section loads as before (``gate = None``), and a gate section
without the method's fields as the ``quantile`` method.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from detectors.base import DetectorError

CALIBRATION_FILE = "calibration.json"
DEFAULT_RATE = 0.05
FALSE_ALARM_DEFINITION = "fraction of all in-distribution samples with score > threshold"


@dataclass(frozen=True)
class GateCalibration:
    """Thresholds on the gate's statistic: the per-step maximum of a score over the relevant
    agents, at a target rate of alarmed steps in in-distribution closed-loop episodes.

    Attributes:
        thresholds: score name -> threshold (the gate alarms when the per-step maximum is
            strictly above it).
        rate: target fraction of alarmed steps (before the gate's hold), in (0, 1).
        achieved: score name -> fraction of the calibration steps alarmed at the threshold.
        steps: gate steps (ego present, prediction made) the thresholds were computed from,
            steps without any relevant agent included (they never alarm).
        relevant_steps: of those, steps with at least one relevant agent.
        episodes: closed-loop episodes run.
        seeds: their seeds.
        scenario: the scenario (name or path) and shift level, e.g. ``"sumo_cross@0"``.
        policy: the policy that drove the ego while collecting (``"ungated"``).
        method: ``"quantile"`` (``rate`` is the target fraction of alarmed steps) or
            ``"conformal"`` (``rate`` bounds ``target``).
        target: ``"alarm"`` (quantile), ``"false-alarm"`` or ``"miss"`` (conformal).
        failure: what a failure step is (conformal; ``""`` otherwise).
        samples: statistic name -> calibration values the conformal threshold came from.
        holdout: the held-out check: ``seeds`` and, per statistic, its rates
            (:func:`sim.experiments.gate_conformal.holdout_rates`); empty when none ran.
    """

    thresholds: dict[str, float]
    rate: float
    achieved: dict[str, float] = field(default_factory=dict)
    steps: int = 0
    relevant_steps: int = 0
    episodes: int = 0
    seeds: tuple[int, ...] = ()
    scenario: str = ""
    policy: str = "ungated"
    method: str = "quantile"
    target: str = "alarm"
    failure: str = ""
    samples: dict[str, int] = field(default_factory=dict)
    holdout: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        out = {
            "statistic": "per-step maximum of the score over the gate's relevant agents "
            "(task:SCORE: over the task-relevant agents)",
            "rate": self.rate,
            "false_alarm": "fraction of in-distribution closed-loop steps with max > threshold",
            "thresholds": self.thresholds,
            "achieved_rate": self.achieved,
            "steps": self.steps,
            "relevant_steps": self.relevant_steps,
            "episodes": self.episodes,
            "seeds": list(self.seeds),
            "scenario": self.scenario,
            "policy": self.policy,
            "method": self.method,
            "target": self.target,
        }
        if self.method == "conformal":
            out["false_alarm"] = "fraction of a rollout's non-failure steps with max > threshold"
            out["failure"] = self.failure
            out["samples"] = self.samples
        if self.holdout:
            out["holdout"] = self.holdout
        return out

    @classmethod
    def from_json(cls, raw: Mapping) -> GateCalibration:
        return cls(
            thresholds={str(k): float(v) for k, v in raw["thresholds"].items()},
            rate=float(raw["rate"]),
            achieved={str(k): float(v) for k, v in raw.get("achieved_rate", {}).items()},
            steps=int(raw.get("steps", 0)),
            relevant_steps=int(raw.get("relevant_steps", 0)),
            episodes=int(raw.get("episodes", 0)),
            seeds=tuple(int(s) for s in raw.get("seeds", ())),
            scenario=str(raw.get("scenario", "")),
            policy=str(raw.get("policy", "ungated")),
            method=str(raw.get("method", "quantile")),
            target=str(raw.get("target", "alarm")),
            failure=str(raw.get("failure", "")),
            samples={str(k): int(v) for k, v in raw.get("samples", {}).items()},
            holdout=dict(raw.get("holdout", {})),
        )


@dataclass(frozen=True)
class Calibration:
    """Thresholds per score and where they came from.

    Attributes:
        thresholds: score name -> threshold (alarm when the score is strictly above it).
        rate: target false-alarm rate on in-distribution data, in (0, 1).
        num_samples: in-distribution samples the thresholds were computed from.
        weights_hash: :func:`weights_hash` of the weights directory ("" if unknown).
        achieved: score name -> false-alarm rate on the calibration samples themselves.
        data: the data sets (paths or names) used.
        gate: thresholds on the gate's per-step maximum (``None``: not calibrated).
    """

    thresholds: dict[str, float]
    rate: float
    num_samples: int
    weights_hash: str = ""
    achieved: dict[str, float] = field(default_factory=dict)
    data: tuple[str, ...] = ()
    gate: GateCalibration | None = None

    @property
    def scores(self) -> tuple[str, ...]:
        return tuple(self.thresholds)

    def policy_thresholds(self) -> dict[str, float]:
        """Score name -> the threshold a gated policy uses: the gate threshold when the
        ``gate`` section has one for that score, else the per-agent threshold."""
        out = dict(self.thresholds)
        if self.gate is not None:
            out.update(self.gate.thresholds)
        return out

    def with_gate(self, gate: GateCalibration | None) -> Calibration:
        """A copy with ``gate`` as its gate section."""
        return replace(self, gate=gate)

    def to_json(self) -> dict:
        out = {
            "rate": self.rate,
            "false_alarm": FALSE_ALARM_DEFINITION,
            "num_samples": self.num_samples,
            "scores": list(self.thresholds),
            "thresholds": self.thresholds,
            "achieved_rate": self.achieved,
            "weights_hash": self.weights_hash,
            "data": list(self.data),
        }
        if self.gate is not None:
            out["gate"] = self.gate.to_json()
        return out

    def save(self, weights_dir: Path | str) -> Path:
        """Write ``weights_dir/calibration.json`` atomically; returns its path."""
        path = Path(weights_dir) / CALIBRATION_FILE
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(self.to_json(), indent=2) + "\n")
        tmp.replace(path)
        return path


def calibrate(
    scores: Mapping[str, np.ndarray],
    rate: float = DEFAULT_RATE,
    weights_hash: str = "",
    data: Sequence[str] = (),
) -> Calibration:
    """Thresholds at false-alarm ``rate`` from in-distribution scores.

    Args:
        scores: score name -> ``(M,)`` values on M in-distribution samples (all the same M).
        rate: target false-alarm rate in (0, 1).
        weights_hash: recorded in the file, checked by :func:`load_calibration`.
        data: names of the data sets, recorded in the file.
    """
    if not 0.0 < rate < 1.0 or not math.isfinite(rate):
        raise DetectorError(f"false-alarm rate must be in (0, 1), got {rate}")
    if not scores:
        raise DetectorError("no scores to calibrate")
    sizes = {np.asarray(v).shape for v in scores.values()}
    if len(sizes) != 1 or len(next(iter(sizes))) != 1:
        raise DetectorError(f"every score needs the same (M,) samples, got shapes {sorted(sizes)}")
    m = next(iter(sizes))[0]
    if m == 0:
        raise DetectorError("no in-distribution samples to calibrate on")
    thresholds, achieved = {}, {}
    for name, v in scores.items():
        v = np.asarray(v, dtype=np.float64)
        if not np.isfinite(v).all():
            raise DetectorError(f"score {name!r} has non-finite values; calibrate on Scores")
        t = float(np.quantile(v, 1.0 - rate, method="higher"))
        thresholds[name] = t
        achieved[name] = float((v > t).mean())
    return Calibration(thresholds, float(rate), int(m), weights_hash, achieved, tuple(data))


ROOT_MODELS = ("ensemble", "edl")
"""The model folders a calibration at a weights root covers (GRIP+++ and its EDL variant,
``predguard calibrate --weights ROOT``); other families keep their own ``calibration.json``
in their model folder."""


def covers(calibration_dir: Path | str, model_dir: Path | str) -> bool:
    """Whether thresholds in ``calibration_dir`` can belong to the model in ``model_dir``:
    the model folder itself, or a weights root (no ``config.json``) above one of the
    :data:`ROOT_MODELS` folders."""
    cal, model = Path(calibration_dir).resolve(), Path(model_dir).resolve()
    if cal == model:
        return True
    if (cal / "config.json").is_file() or not model.is_relative_to(cal):
        return False
    return model.relative_to(cal).parts[0] in ROOT_MODELS


def weights_hash(weights_dir: Path | str) -> str:
    """16-hex SHA-256 over the relative paths and contents of every weight file.

    Only weight files count (``*.safetensors`` and the models' ``config.json``), so
    calibrating, or editing a model card beside the weights, does not change the hash. Of a
    weights root (no ``config.json`` of its own) the sub-folders other than the models the
    calibration covers, ``ensemble/`` and ``edl/`` (as ``predictors.registry.find_models``),
    do not count, so that shipping or retraining another family beside them (``pgp/``, ...)
    leaves their calibration valid.
    """
    root = Path(weights_dir)
    h = hashlib.sha256()
    covered = None if (root / "config.json").is_file() else ROOT_MODELS
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        if not (path.suffix == ".safetensors" or path.name == "config.json"):
            continue
        parts = path.relative_to(root).parts
        if covered is not None and len(parts) > 1 and parts[0] not in covered:
            continue
        h.update(str(path.relative_to(root)).encode())
        with open(path, "rb") as fh:
            for chunk in iter(lambda fh=fh: fh.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()[:16]


def load_calibration(
    weights_dir: Path | str, check_hash: bool = True, model_dir: Path | str | None = None
) -> Calibration:
    """The calibration stored with the weights in ``weights_dir``, or one clear error.

    Args:
        weights_dir: the folder holding ``calibration.json``.
        check_hash: refuse a calibration whose recorded weights hash is not that of the
            weights in ``weights_dir`` now.
        model_dir: the model the thresholds will gate (with ``check_hash``): refused unless
            the calibration covers it (:func:`covers`), so that one family never runs on
            thresholds calibrated for another.

    Raises:
        DetectorError: missing or unreadable file, stale hash, or another model's thresholds.
    """
    root = Path(weights_dir)
    path = root / CALIBRATION_FILE
    hint = f"run `predguard calibrate --weights {root} DATA`"
    if not path.is_file():
        raise DetectorError(f"weights at {root} have no {CALIBRATION_FILE}; {hint}")
    try:
        raw = json.loads(path.read_text())
        cal = Calibration(
            thresholds={str(k): float(v) for k, v in raw["thresholds"].items()},
            rate=float(raw["rate"]),
            num_samples=int(raw["num_samples"]),
            weights_hash=str(raw.get("weights_hash", "")),
            achieved={str(k): float(v) for k, v in raw.get("achieved_rate", {}).items()},
            data=tuple(raw.get("data", ())),
            gate=GateCalibration.from_json(raw["gate"]) if raw.get("gate") else None,
        )
    except (json.JSONDecodeError, KeyError, TypeError, ValueError, AttributeError) as exc:
        raise DetectorError(f"{path}: not a valid calibration file ({exc}); {hint}") from None
    if check_hash and cal.weights_hash and model_dir is not None and not covers(root, model_dir):
        owner = root if (root / "config.json").is_file() else "/".join(ROOT_MODELS)
        raise DetectorError(
            f"{path} holds the thresholds of {owner}, not of the model in {model_dir}: "
            f"calibrate that model and pass its folder as --calibration"
        )
    if check_hash and cal.weights_hash:
        current = weights_hash(root)
        if current != cal.weights_hash:
            raise DetectorError(
                f"{path} belongs to other weights (hash {cal.weights_hash}, the weights now "
                f"hash to {current}); {hint}"
            )
    return cal
