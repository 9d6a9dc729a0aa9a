"""The run factory: what an episode is run with (:class:`RunSpec`) and the parts it needs.

Every command that drives episodes (``run``, ``sweep``, ``calibrate-gate``, ``collect``, the
demo and the benchmarks) describes them with one :class:`RunSpec` and builds the predictor,
detector and calibration with :func:`build_components`. The predictor comes from
:mod:`predictors.registry` by family name (``grip``, ``grip_edl``, ``kinematic``, ...) or is
a class named ``module:attr`` (tests, user predictors); the weights folder's layout is the
registry's business alone.
"""

from __future__ import annotations

import importlib
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

from detectors.calibration import Calibration
from detectors.detector import FailureDetector
from predictors.base import Predictor, PredictorError
from scenarios.spec import Scenario
from sim.errors import SimError
from sim.experiments.episode_pool import one_thread


@dataclass(frozen=True)
class RunSpec:
    """Everything that selects an episode's scenario and components (picklable, hashable).

    Attributes:
        scenario: a preset name or a TOML path.
        shift_axes: the shift axes (``None``: every axis of the scenario).
        predictor: a registered family (:func:`predictors.registry.families`) or
            ``module:attr`` (a class built without arguments).
        weights: a weights root or a model folder (``None``: the shipped weights); only for
            families with weights.
        calibration: a folder with ``calibration.json`` (``None``: the weights root of a
            family with weights; required for gated policies otherwise).
        predict_every: the loop predicts every this many steps.
        overrides: fields of the scenario's ``episode`` section to replace (tests, demo,
            ``calibrate-gate --duration-s``).
        end_after_cleared_s: end each episode this many seconds after the ego cleared the
            junction (``LoopConfig.end_after_cleared_s``); ``None``: run to the horizon.

    Raises:
        SimError: ``end_after_cleared_s`` negative or not finite.
    """

    scenario: str
    shift_axes: tuple[str, ...] | None = None
    predictor: str = "grip"
    weights: str | None = None
    calibration: str | None = None
    predict_every: int = 1
    overrides: dict = field(default_factory=dict, hash=False)
    end_after_cleared_s: float | None = None

    def __post_init__(self) -> None:
        margin = self.end_after_cleared_s
        if margin is not None and not (math.isfinite(margin) and margin >= 0.0):
            raise SimError(f"end_after_cleared_s must be a finite number >= 0, got {margin}")

    def scenario_at(self, level: float) -> Scenario:
        """The resolved scenario at shift ``level`` with the episode overrides applied.

        Raises:
            ScenarioError: a bad scenario, level, axis or override.
        """
        from scenarios.loader import load_scenario

        scenario = load_scenario(self.scenario, shift_level=level, shift_axes=self.shift_axes)
        if self.overrides:
            episode = scenario.episode.model_copy(update=self.overrides)
            scenario = scenario.model_copy(update={"episode": episode})
        return scenario


@dataclass(frozen=True)
class Components:
    """What :func:`build_components` builds.

    Attributes:
        predictor: the predictor.
        detector: the failure detector (every registered score).
        calibration: thresholds (``None`` when not needed and not asked for).
        model_dir: the folder the predictor's weights were read from (``None``: no weights).
        calibration_dir: the folder ``calibration.json`` was read from, if any.
    """

    predictor: Predictor
    detector: FailureDetector
    calibration: Calibration | None
    model_dir: Path | None = None
    calibration_dir: Path | None = None


_CACHE: dict[tuple, Components] = {}


def build_components(spec: RunSpec, need_calibration: bool) -> Components:
    """The predictor, detector and calibration of ``spec``, cached per process.

    Loading a family with weights also puts torch on one thread for this process: the loop
    predicts one small scene per step, where intra-op threads only add synchronisation.

    Args:
        spec: the run's spec.
        need_calibration: a gated policy will run (the calibration must exist).

    Raises:
        SimError: an unknown predictor or one that cannot be built, a gated policy with a
            weights-less predictor and no ``spec.calibration``.
        PredictorError, DetectorError: unreadable weights or calibration (one line).
    """
    key = (spec.predictor, spec.weights, spec.calibration, need_calibration)
    if key in _CACHE:
        return _CACHE[key]
    from detectors.calibration import load_calibration
    from predictors import registry

    model_dir: Path | None = None
    cal_dir: Path | None = Path(spec.calibration) if spec.calibration else None
    if ":" in spec.predictor:
        predictor = _import_predictor(spec.predictor)
    else:
        try:
            family = registry.family(spec.predictor)
        except PredictorError as exc:
            raise SimError(f"{exc}, or module:attr") from None
        if family.subdir is None and spec.weights is not None:
            raise SimError(f"predictor {spec.predictor!r} has no weights; drop --weights")
        if family.subdir is not None:
            one_thread()
            model_dir = registry.model_dir(family.name, spec.weights)
            assert model_dir is not None
            if cal_dir is None:
                cal_dir = registry.calibration_dir(model_dir)
        predictor = family.loader()(model_dir)
    if need_calibration and cal_dir is None:
        raise SimError(f"gated policies with predictor {spec.predictor!r} need --calibration DIR")
    calibration = None
    if cal_dir is not None and (need_calibration or spec.calibration):
        # the hash check ties thresholds to the weights they were calibrated for, and to
        # the model (family) they gate
        calibration = load_calibration(
            cal_dir, check_hash=model_dir is not None, model_dir=model_dir
        )
    else:
        cal_dir = None
    built = Components(predictor, FailureDetector(), calibration, model_dir, cal_dir)
    _CACHE[key] = built
    return built


def _import_predictor(name: str) -> Predictor:
    """An instance of the class ``module:attr``."""
    mod, _, attr = name.partition(":")
    if os.getcwd() not in sys.path:
        sys.path.append(os.getcwd())  # like `python -m`: modules of the working directory
    try:
        return getattr(importlib.import_module(mod), attr)()
    except (ImportError, AttributeError) as exc:
        raise SimError(f"cannot load predictor {name!r}: {exc}") from None


def check_policy(name: str) -> None:
    """Raise SimError for an unknown policy or score (thresholds are checked later)."""
    from detectors.scores import score_names
    from sim.gating.policies import make_policy, needs_calibration

    th = {name.strip().partition(":")[2]: 0.0} if needs_calibration(name) else None
    make_policy(name, thresholds=th, score_names=score_names(), dt_s=0.1)
