"""Predictor families by name, and the one place that knows the weights folder's layout.

A weights *root* holds one sub-folder per trained model family and the calibration::

    ROOT/ensemble/        GRIP+++ deep ensemble      (family "grip")
    ROOT/edl/             GRIP+++ evidential model   (family "grip_edl")
    ROOT/<family>/        any other registered family with weights (e.g. "trajectron", "pgp")
    ROOT/calibration.json thresholds of the failure detector (``predguard calibrate``)

A family registers a loader, ``load(model_dir | None) -> Predictor``, and the sub-folder its
weights live in (``None`` for families without weights, such as the kinematic baseline).
Loaders import their model code lazily, so naming a family costs nothing until it is loaded.
"""

from __future__ import annotations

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
        load: builds the predictor from its model folder (``None`` when ``subdir`` is None).
        subdir: the family's folder under a weights root, or ``None`` (no weights).
        summary: one line for help texts.
    """

    name: str
    load: Callable[[Path | None], Predictor]
    subdir: str | None
    summary: str = ""


_FAMILIES: dict[str, Family] = {}


def register(
    name: str, load: Callable[[Path | None], Predictor], subdir: str | None, summary: str = ""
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


def load(name: str, weights: Path | str | None = None) -> Predictor:
    """Family ``name``'s predictor from ``weights`` (see :func:`model_dir`)."""
    return family(name).load(model_dir(name, weights))


def _load_grip(path: Path | None) -> Predictor:
    from predictors.checkpoint import load_predictor

    assert path is not None
    return load_predictor(path)


def _load_kinematic(path: Path | None) -> Predictor:
    from predictors.baselines.kinematic import KinematicPredictor

    return KinematicPredictor()


register("grip", _load_grip, "ensemble", "GRIP+++ deep ensemble (K = 5)")
register("grip_edl", _load_grip, "edl", "GRIP+++ with an evidential (EDL) maneuver head")
register("kinematic", _load_kinematic, None, "constant velocity / turn rate per maneuver")
register(
    "trajectron",
    lambda p: __import__("predictors.trajectron").trajectron.load(p),
    "trajectron",
    "Trajectron++-style CVAE deep ensemble",
)
