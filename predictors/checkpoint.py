"""Checkpoints: ``weights.safetensors`` (stacked ``(K, ...)`` tensors) plus ``config.json``.

Never pickled: tensors go through safetensors, everything else is JSON. The first part of
this module is the format every model family shares (:func:`write_checkpoint`,
:func:`read_config_json`, :func:`check_arch`, :func:`check_members`, :func:`read_weights`,
:func:`load_stacked`:
one-line :class:`~predictors.base.PredictorError` for anything that is not such a
checkpoint: wrong JSON types, sizes out of bounds, truncated or garbage safetensors, wrong
tensor names, shapes or dtypes, NaN or infinite weights, a weights file whose SHA-256
differs from ``config.json``'s ``weights_sha256``); the second is GRIP+++'s checkpoint.

GRIP+++'s ``config.json`` holds ``format_version``, ``model`` (``grip_ensemble`` or
``grip_edl``), ``members`` (K), ``arch`` (:class:`~predictors.grip.model.GripConfig`),
``normalisation`` (frame and scales of ``features.py``), ``kinds``, ``maneuvers``,
``th``/``tf``/``frame_dt_s``, ``data_manifest_hash``
(:func:`predictors.data.dataset.manifest_hash` of the training data), ``training`` (the
:class:`~predictors.grip.train.TrainConfig`), ``metrics`` and ``weights_sha256`` (checked at
load when present; the shipped weights predate it, their calibration's weight hash covers
them).

Shipped layout (``predictors.registry.default_weights_root()`` = ``predictors/weights``; the
layout of a weights root is defined in :mod:`predictors.registry` alone)::

    predictors/weights/ensemble/   config.json, weights.safetensors   (GRIP+++, K = 5)
    predictors/weights/edl/        config.json, weights.safetensors   (EDL, K = 1)
    predictors/weights/MODEL_CARD.md
"""

from __future__ import annotations

import json
import math
from dataclasses import fields
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from predictors.base import FRAME_DT_S, KINDS, MANEUVERS, TF, TH, PredictorError
from predictors.data.dataset import file_sha256
from predictors.grip.features import POS_SCALE_M, SPEED_SCALE_MPS
from predictors.grip.model import GripConfig, GripNet, param_shapes
from predictors.grip.predictor import GripPredictor
from predictors.stacked import StackedNet

CONFIG = "config.json"
WEIGHTS = "weights.safetensors"
MAX_MEMBERS = 64
MAX_WIDTH = 4096
"""Bounds on ``members`` and on each integer of ``arch``: beyond them a config is corrupt,
and building the network would allocate without bound."""

# ------------------------------------------------------------------ the shared format


def write_checkpoint(net: StackedNet, out_dir: Path | str, config: dict) -> Path:
    """Write ``net``'s parameters to ``out_dir/weights.safetensors`` and ``config``, after
    the file's ``weights_sha256``, to ``out_dir/config.json`` (the folder is created);
    returns the folder."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tensors = {name: t.detach().contiguous().clone() for name, t in net.state().items()}
    save_file(tensors, str(out / WEIGHTS))
    config = {"weights_sha256": file_sha256(out / WEIGHTS), **config}
    (out / CONFIG).write_text(json.dumps(config, indent=2))
    return out


def checkpoint_config(
    net: StackedNet,
    format_version: int,
    model: str,
    conventions: dict,
    data_manifest_hash: str = "",
    training: dict | None = None,
    metrics: dict | None = None,
    output_rule: dict | None = None,
) -> dict:
    """The ``config.json`` of a family's checkpoint, in the shared key order:
    ``format_version``, ``model``, ``members``, ``arch``, the family's ``conventions`` (input
    normalisation, kinds, ...), ``th``/``tf``/``frame_dt_s``, its ``output_rule`` (e.g. the
    draws' ``samples`` and ``seed``), ``data_manifest_hash``, ``training``, ``metrics``."""
    return {
        "format_version": format_version,
        "model": model,
        "members": net.members,
        "arch": net.cfg.to_dict(),
        **conventions,
        "th": TH,
        "tf": TF,
        "frame_dt_s": FRAME_DT_S,
        **(output_rule or {}),
        "data_manifest_hash": data_manifest_hash,
        "training": training or {},
        "metrics": metrics or {},
    }


def expected_config(format_version: int, model: str, conventions: dict) -> dict[str, Any]:
    """The keys a family's ``config.json`` must hold for this code to read it: the mirror of
    :func:`checkpoint_config`'s ``format_version``, ``model``, ``conventions`` and
    ``th``/``tf``/``frame_dt_s`` (for :func:`read_config_json`'s ``expect``)."""
    return {
        "format_version": format_version,
        "model": model,
        **conventions,
        "th": TH,
        "tf": TF,
        "frame_dt_s": FRAME_DT_S,
    }


def read_config_json(model_dir: Path | str, expect: dict[str, Any], written_by: str) -> dict:
    """``config.json`` of a checkpoint folder, with every key of ``expect`` equal to its
    value (this code's conventions).

    Args:
        model_dir: the folder.
        expect: keys and the values this code requires.
        written_by: the command that writes such checkpoints (for the missing-file error).

    Raises:
        PredictorError: one line: no ``config.json``, unreadable, not a JSON object, or a key
            of ``expect`` with another value.
    """
    d = Path(model_dir)
    path = d / CONFIG
    if not path.is_file():
        raise PredictorError(f"{d}: no {CONFIG}; expected a checkpoint written by {written_by}")
    try:
        cfg = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise PredictorError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except (OSError, UnicodeDecodeError, RecursionError) as exc:
        raise PredictorError(f"{path}: cannot read ({type(exc).__name__})") from None
    if not isinstance(cfg, dict):
        raise PredictorError(f"{path}: expected a JSON object, got {type(cfg).__name__}")
    for key, want in expect.items():
        if cfg.get(key) != want:
            raise PredictorError(f"{path}: {key} is {cfg.get(key)!r}, this code expects {want!r}")
    return cfg


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def check_arch(arch: object, config_cls: type, where: Path) -> Any:
    """``config.json``'s ``arch`` as ``config_cls`` (a dataclass of int and float sizes):
    exactly its fields, integers in ``1..MAX_WIDTH``, other numbers finite and positive.

    Raises:
        PredictorError: one line naming the first offending key.
    """
    known = {f.name: f for f in fields(config_cls)}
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
    return config_cls(**arch)


def check_members(value: object, where: Path) -> int:
    """``config.json``'s ``members``: an integer in ``1..MAX_MEMBERS``.

    Raises:
        PredictorError: one line.
    """
    if not _is_int(value) or not 1 <= value <= MAX_MEMBERS:
        raise PredictorError(
            f"{where}: members must be an integer in 1..{MAX_MEMBERS}, got {value!r}"
        )
    return int(value)


def read_weights(
    model_dir: Path | str, shapes: dict[str, tuple[int, ...]], want_sha256: object = None
) -> dict[str, torch.Tensor]:
    """The tensors of ``weights.safetensors``, checked against ``shapes`` (every tensor by
    name with its stacked shape), as float32.

    Args:
        model_dir: the folder.
        shapes: the tensors the architecture implies, ``(K, ...)``.
        want_sha256: ``config.json``'s ``weights_sha256``, or None (not recorded).

    Raises:
        PredictorError: one line for a missing, truncated or garbage file, tensors of other
            names, shapes or dtypes, NaN or infinite values, or another SHA-256.
    """
    path = Path(model_dir) / WEIGHTS
    try:
        tensors = load_file(str(path))
    except (FileNotFoundError, SafetensorError, OSError, ValueError, RuntimeError) as exc:
        reason = " ".join(str(exc).split())[:200]
        raise PredictorError(f"{path}: cannot read safetensors weights ({reason})") from None
    if set(tensors) != set(shapes):
        missing, extra = sorted(set(shapes) - set(tensors)), sorted(set(tensors) - set(shapes))
        raise PredictorError(f"{path}: tensors missing {missing} / unexpected {extra}")
    for name, shape in shapes.items():
        tensor = tensors[name]
        if tuple(tensor.shape) != shape:
            raise PredictorError(
                f"{path}: tensor {name} has shape {tuple(tensor.shape)}, the config implies {shape}"
            )
        if not tensor.dtype.is_floating_point:
            raise PredictorError(f"{path}: tensor {name} is {tensor.dtype}, not a float")
        if not bool(torch.isfinite(tensor).all()):
            bad = int((~torch.isfinite(tensor)).sum())
            raise PredictorError(
                f"{path}: tensor {name} holds {bad} NaN or infinite values; "
                "the checkpoint is corrupt (every prediction would be invalid)"
            )
    # last: the checks above name what is wrong with a replaced file; this catches the rest
    if want_sha256 is not None and file_sha256(path) != want_sha256:
        raise PredictorError(
            f"{path}: SHA-256 differs from config.json's weights_sha256 (corrupt or replaced "
            "weights)"
        )
    return {n: t.to(torch.float32) for n, t in tensors.items()}


def load_stacked(
    model_dir: Path | str, cfg: dict, config_cls: type, net_cls: type, shapes_of
) -> StackedNet:
    """The evaluation-mode network of a checked ``cfg`` (``config.json``): its ``arch`` as
    ``config_cls`` (:func:`check_arch`), its ``members`` (:func:`check_members`), and the
    weights in ``model_dir`` at the shapes ``shapes_of(arch)`` per member
    (:func:`read_weights`), loaded into ``net_cls(arch, members)``.

    Raises:
        PredictorError: one line, from those checks.
    """
    d = Path(model_dir)
    arch = check_arch(cfg.get("arch"), config_cls, d / CONFIG)
    members = check_members(cfg.get("members"), d / CONFIG)
    shapes = {n: (members, *s) for n, s in shapes_of(arch).items()}
    tensors = read_weights(d, shapes, cfg.get("weights_sha256"))
    net = net_cls(arch, members)
    net.load_state(tensors)
    return net.eval()


# ------------------------------------------------------------------ GRIP+++

FORMAT_VERSION = 1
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
    conventions = {
        "normalisation": NORMALISATION,
        "kinds": list(KINDS),
        "maneuvers": list(MANEUVERS),
    }
    model = "grip_edl" if edl else "grip_ensemble"
    config = checkpoint_config(
        net, FORMAT_VERSION, model, conventions, data_manifest_hash, training, metrics
    )
    return write_checkpoint(net, out_dir, config)


def read_config(model_dir: Path | str) -> dict:
    """``config.json`` of a GRIP+++ checkpoint, checked against this code; one-line errors."""
    expect = {
        "format_version": FORMAT_VERSION,
        "kinds": list(KINDS),
        "maneuvers": list(MANEUVERS),
        "th": TH,
        "tf": TF,
        "frame_dt_s": FRAME_DT_S,
        "normalisation": NORMALISATION,
    }
    cfg = read_config_json(model_dir, expect, "`predguard train`")
    if cfg.get("model") not in MODELS:
        path = Path(model_dir) / CONFIG
        raise PredictorError(f"{path}: model is {cfg.get('model')!r}, expected one of {MODELS}")
    return cfg


def load_net(model_dir: Path | str) -> tuple[GripNet, dict]:
    """The stacked network and config of a checkpoint directory.

    Raises:
        PredictorError: one line for a missing, unreadable or mistyped ``config.json``, a
            truncated or garbage ``weights.safetensors``, tensors of the wrong names, shapes
            or dtype, and tensors holding NaN or infinities.
    """
    cfg = read_config(model_dir)
    return load_stacked(model_dir, cfg, GripConfig, GripNet, param_shapes), cfg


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
