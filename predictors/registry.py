"""Predictor families by name, and the one place that knows the weights folder's layout.

A weights *root* holds one sub-folder per trained model family and the calibration::

    ROOT/ensemble/        GRIP+++ deep ensemble      (family "grip")
    ROOT/edl/             GRIP+++ evidential model   (family "grip_edl")
    ROOT/<family>/        any other registered family with weights (e.g. "trajectron", "pgp")
    ROOT/calibration.json thresholds of the failure detector (``predguard calibrate``)

A family registers its loader as an entry point, ``"module:function"`` with ``function(model_dir
| None) -> Predictor`` (as gymnasium registers environments), and the sub-folder its weights
live in (``None`` for families without weights, such as the kinematic baseline). The module is
imported only when the family is loaded: naming a family costs nothing, and this module
imports no family (a family's own code may read the layout from here).
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from predictors.base import Predictor, PredictorError

CALIBRATION_FILE = "calibration.json"
CONFIG_FILE = "config.json"


@dataclass(frozen=True)
class Family:
    """A registered predictor family.

    Attributes:
        name: what users type (``--predictor NAME``).
        load: builds the predictor from its model folder (``None`` when ``subdir`` is None):
            a callable, or its entry point ``"module:function"``.
        subdir: the family's folder under a weights root, or ``None`` (no weights).
        summary: one line for help texts.
    """

    name: str
    load: Callable[[Path | None], Predictor] | str
    subdir: str | None
    summary: str = ""

    def loader(self) -> Callable[[Path | None], Predictor]:
        """The loader itself (the entry point's module imported on first use)."""
        if callable(self.load):
            return self.load
        module, _, attr = self.load.partition(":")
        try:
            return getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            msg = f"predictor {self.name!r}: cannot load {self.load}: {exc}"
            raise PredictorError(msg) from None


_FAMILIES: dict[str, Family] = {}


def register(
    name: str,
    load: Callable[[Path | None], Predictor] | str,
    subdir: str | None,
    summary: str = "",
) -> None:
    """Register a family (a second registration under one name replaces the first)."""
    _FAMILIES[name] = Family(name, load, subdir, summary)


def families() -> dict[str, Family]:
    """Every registered family, by name."""
    return dict(_FAMILIES)


def default_weights_root() -> Path:
    """The shipped weights root, ``predictors/weights``."""
    return Path(__file__).resolve().parent / "weights"


def family(name: str) -> Family:
    """The family called ``name``; one line listing the known ones if there is none."""
    try:
        return _FAMILIES[name]
    except KeyError:
        known = ", ".join(sorted(_FAMILIES))
        raise PredictorError(f"unknown predictor {name!r}; known: {known}") from None


def model_dir(name: str, weights: Path | str | None = None) -> Path | None:
    """The folder holding family ``name``'s weights.

    ``weights`` may be a weights root (the family's sub-folder is used) or the model folder
    itself (it holds ``config.json``); ``None`` means the shipped root. Families without
    weights give ``None``.

    Raises:
        PredictorError: the folder has no checkpoint of that family.
    """
    fam = family(name)
    if fam.subdir is None:
        return None
    root = Path(weights) if weights is not None else default_weights_root()
    if (root / CONFIG_FILE).is_file():
        return root
    if (root / fam.subdir / CONFIG_FILE).is_file():
        return root / fam.subdir
    raise PredictorError(
        f"{root}: no {name} checkpoint; expected {CONFIG_FILE} here or in {fam.subdir}/"
    )


def weights_root(model: Path | str) -> Path:
    """The weights root a model folder belongs to (its parent when it is a family folder
    with a ``calibration.json`` beside it, else the folder itself)."""
    model = Path(model)
    if (model / CONFIG_FILE).is_file() and (model.parent / CALIBRATION_FILE).is_file():
        return model.parent
    return model


def calibration_dir(model: Path | str) -> Path:
    """Where the thresholds of the model in ``model`` are looked for: its own folder when it
    holds a ``calibration.json`` (the sampling families, ``offline_generative calibrate``),
    else its :func:`weights_root` (``predguard calibrate --weights ROOT`` for GRIP+++). Whether
    the thresholds found there belong to the model is
    :func:`detectors.calibration.load_calibration`'s check."""
    model = Path(model)
    return model if (model / CALIBRATION_FILE).is_file() else weights_root(model)


def load(name: str, weights: Path | str | None = None) -> Predictor:
    """Family ``name``'s predictor from ``weights`` (see :func:`model_dir`)."""
    return family(name).loader()(model_dir(name, weights))


def find_models(weights: Path | str) -> dict[str, Path]:
    """The GRIP model folders of ``weights``, keyed ``ensemble`` (family ``grip``) and
    ``edl`` (family ``grip_edl``): ``weights`` itself when it is one checkpoint (keyed by its
    ``config.json`` model), else each family folder that holds a checkpoint.

    Raises:
        PredictorError: no checkpoint at all.
    """
    root = Path(weights)
    if (root / CONFIG_FILE).is_file():
        try:
            model = json.loads((root / CONFIG_FILE).read_text()).get("model")
        except (OSError, ValueError, AttributeError) as exc:
            raise PredictorError(f"{root / CONFIG_FILE}: not a checkpoint config ({exc})") from None
        kind = "edl" if model == "grip_edl" else "ensemble"
        return {kind: root}
    found = {}
    for key, name in (("ensemble", "grip"), ("edl", "grip_edl")):
        subdir = family(name).subdir
        if subdir is not None and (root / subdir / CONFIG_FILE).is_file():
            found[key] = root / subdir
    if not found:
        raise PredictorError(
            f"{root}: no checkpoint here; expected {CONFIG_FILE} or ensemble/ and/or edl/ "
            "subdirectories"
        )
    return found


register("grip", "predictors.checkpoint:load_model", "ensemble", "GRIP+++ deep ensemble (K = 5)")
register("grip_edl", "predictors.checkpoint:load_model", "edl", "GRIP+++ with an EDL head")
register(
    "kinematic",
    "predictors.baselines.kinematic:load_model",
    None,
    "constant velocity / turn rate per maneuver",
)
register(
    "trajectron",
    "predictors.trajectron:load",
    "trajectron",
    "Trajectron++-style CVAE deep ensemble",
)
register("pgp", "predictors.pgp.checkpoint:load_predictor", "pgp", "PGP-style lane-graph ensemble")
