"""Checkpoints: ``weights.safetensors`` (stacked ``(K, ...)`` tensors) plus ``config.json``.

Never pickled: tensors go through safetensors, everything else is JSON. ``config.json``
holds ``format_version``, ``model`` (``grip_ensemble`` or ``grip_edl``), ``members`` (K),
``arch`` (:class:`~predictors.grip.model.GripConfig`), ``normalisation`` (frame and scales of
``features.py``), ``kinds``, ``maneuvers``, ``th``/``tf``/``frame_dt_s``,
``data_manifest_hash`` (:func:`predictors.data.dataset.manifest_hash` of the training data),
``training`` (the :class:`~predictors.grip.train.TrainConfig`), ``metrics`` and
``weights_sha256`` (checked at load when present; the shipped weights predate it, their
calibration's weight hash covers them). Loading refuses, with one line, anything that is
not such a checkpoint: wrong JSON types, sizes out of bounds, truncated or garbage
safetensors, wrong tensor names, shapes or dtypes, and NaN or infinite weights.

Shipped layout (``predictors.registry.default_weights_root()`` = ``predictors/weights``; the
layout of a weights root is defined in :mod:`predictors.registry` alone)::

    predictors/weights/ensemble/   config.json, weights.safetensors   (GRIP+++, K = 5)
    predictors/weights/edl/        config.json, weights.safetensors   (EDL, K = 1)
    predictors/weights/MODEL_CARD.md
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import fields
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from predictors.base import FRAME_DT_S, KINDS, MANEUVERS, TF, TH, PredictorError
from predictors.grip.features import POS_SCALE_M, SPEED_SCALE_MPS
from predictors.grip.model import GripConfig, GripNet, param_shapes
from predictors.grip.predictor import GripPredictor

FORMAT_VERSION = 1
CONFIG = "config.json"
WEIGHTS = "weights.safetensors"
MODELS = ("grip_ensemble", "grip_edl")
NORMALISATION = {
    "frame": "agent-centric: origin at the current position, x along the current heading",
    "pos_scale_m": POS_SCALE_M,
    "speed_scale_mps": SPEED_SCALE_MPS,
}


def save_checkpoint(
    net: GripNet,
    out_dir: Path | str,
    edl: bool = False,
    data_manifest_hash: str = "",
    training: dict | None = None,
    metrics: dict | None = None,
) -> Path:
    """Write ``net`` to ``out_dir`` (created); returns the directory."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tensors = {name: t.detach().contiguous().clone() for name, t in net.state().items()}
    save_file(tensors, str(out / WEIGHTS))
    config = {
        "weights_sha256": _sha256(out / WEIGHTS),
        "format_version": FORMAT_VERSION,
        "model": "grip_edl" if edl else "grip_ensemble",
        "members": net.members,
        "arch": net.cfg.to_dict(),
        "normalisation": NORMALISATION,
        "kinds": list(KINDS),
        "maneuvers": list(MANEUVERS),
        "th": TH,
        "tf": TF,
        "frame_dt_s": FRAME_DT_S,
        "data_manifest_hash": data_manifest_hash,
        "training": training or {},
        "metrics": metrics or {},
    }
    (out / CONFIG).write_text(json.dumps(config, indent=2))
    return out


def read_config(model_dir: Path | str) -> dict:
    """``config.json`` of a checkpoint, checked against this code; one-line errors."""
    d = Path(model_dir)
    path = d / CONFIG
    if not path.is_file():
        raise PredictorError(
            f"{d}: no {CONFIG}; expected a checkpoint written by `predguard train`"
        )
    try:
        cfg = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise PredictorError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except (OSError, UnicodeDecodeError, RecursionError) as exc:
        raise PredictorError(f"{path}: cannot read ({type(exc).__name__})") from None
    if not isinstance(cfg, dict):
        raise PredictorError(f"{path}: expected a JSON object, got {type(cfg).__name__}")
    expect = {
        "format_version": FORMAT_VERSION,
        "kinds": list(KINDS),
        "maneuvers": list(MANEUVERS),
        "th": TH,
        "tf": TF,
        "frame_dt_s": FRAME_DT_S,
        "normalisation": NORMALISATION,
    }
    for key, want in expect.items():
        if cfg.get(key) != want:
            raise PredictorError(f"{path}: {key} is {cfg.get(key)!r}, this code expects {want!r}")
    if cfg.get("model") not in MODELS:
        raise PredictorError(f"{path}: model is {cfg.get('model')!r}, expected one of {MODELS}")
    return cfg


MAX_MEMBERS = 64
MAX_WIDTH = 4096
"""Bounds on ``members`` and on each integer of ``arch``: beyond them a config is corrupt,
and building the network would allocate without bound."""


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _arch(arch: object, where: Path) -> GripConfig:
    """``config.json``'s ``arch`` as a GripConfig: exactly its keys, typed and bounded."""
    known = {f.name: f for f in fields(GripConfig)}
    if not isinstance(arch, dict) or set(arch) != set(known):
        keys = sorted(arch) if isinstance(arch, dict) else type(arch).__name__
        raise PredictorError(f"{where}: arch keys {keys} differ from {sorted(known)}")
    for name, value in arch.items():
        if known[name].type in (int, "int"):
            ok = _is_int(value) and 1 <= value <= MAX_WIDTH
        else:
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            ok = ok and math.isfinite(value) and value > 0
        if not ok:
            raise PredictorError(f"{where}: arch.{name} = {value!r} is not a valid size")
    return GripConfig(**arch)


def load_net(model_dir: Path | str) -> tuple[GripNet, dict]:
    """The stacked network and config of a checkpoint directory.

    Raises:
        PredictorError: one line for a missing, unreadable or mistyped ``config.json``, a
            truncated or garbage ``weights.safetensors``, tensors of the wrong names, shapes
            or dtype, and tensors holding NaN or infinities.
    """
    d = Path(model_dir)
    cfg = read_config(d)
    arch_cfg = _arch(cfg.get("arch"), d / CONFIG)
    members = cfg.get("members")
    if not _is_int(members) or not 1 <= members <= MAX_MEMBERS:
        raise PredictorError(
            f"{d / CONFIG}: members must be an integer in 1..{MAX_MEMBERS}, got {members!r}"
        )
    try:
        tensors = load_file(str(d / WEIGHTS))
    except (FileNotFoundError, SafetensorError, OSError, ValueError, RuntimeError) as exc:
        reason = " ".join(str(exc).split())[:200]
        raise PredictorError(f"{d / WEIGHTS}: cannot read safetensors weights ({reason})") from None
    shapes = {n: (members, *s) for n, s in param_shapes(arch_cfg).items()}
    if set(tensors) != set(shapes):
        missing, extra = sorted(set(shapes) - set(tensors)), sorted(set(tensors) - set(shapes))
        raise PredictorError(f"{d / WEIGHTS}: tensors missing {missing} / unexpected {extra}")
    for name, shape in shapes.items():
        tensor = tensors[name]
        if tuple(tensor.shape) != shape:
            raise PredictorError(
                f"{d / WEIGHTS}: tensor {name} has shape {tuple(tensor.shape)}, "
                f"the config implies {shape}"
            )
        if not tensor.dtype.is_floating_point:
            raise PredictorError(f"{d / WEIGHTS}: tensor {name} is {tensor.dtype}, not a float")
        if not bool(torch.isfinite(tensor).all()):
            bad = int((~torch.isfinite(tensor)).sum())
            raise PredictorError(
                f"{d / WEIGHTS}: tensor {name} holds {bad} NaN or infinite values; "
                "the checkpoint is corrupt (every prediction would be invalid)"
            )
    # last: the checks above name what is wrong with a replaced file; this catches the rest
    want_hash = cfg.get("weights_sha256")
    if want_hash is not None and _sha256(d / WEIGHTS) != want_hash:
        raise PredictorError(
            f"{d / WEIGHTS}: SHA-256 differs from config.json's weights_sha256 (corrupt or "
            "replaced weights)"
        )
    net = GripNet(arch_cfg, members)
    net.load_state({n: t.to(torch.float32) for n, t in tensors.items()})
    return net.eval(), cfg


def load_predictor(model_dir: Path | str) -> GripPredictor:
    """A :class:`~predictors.base.Predictor` from an ensemble or EDL checkpoint directory."""
    net, cfg = load_net(model_dir)
    if cfg["model"] == "grip_edl":
        if net.members != 1:
            raise PredictorError(f"{model_dir}: an EDL checkpoint must have members = 1")
        return GripPredictor(net, evidential=True, name="grip_edl")
    return GripPredictor(net, evidential=False, name=f"grip_ens{net.members}")


def load_model(model_dir: Path | None) -> GripPredictor:
    """The registry's entry point of the ``grip`` and ``grip_edl`` families."""
    if model_dir is None:
        raise PredictorError("the GRIP+++ families need a model folder")
    return load_predictor(model_dir)
