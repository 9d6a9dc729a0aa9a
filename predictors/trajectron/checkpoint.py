"""Checkpoints of the Trajectron++-style ensemble: ``weights.safetensors`` (stacked ``(K, ...)``
tensors) plus ``config.json``; nothing is pickled (the conventions of
:mod:`predictors.checkpoint`).

``config.json`` holds ``format_version``, ``model = "trajectron"``, ``members`` (K), ``arch``
(:class:`~predictors.trajectron.model.TrajectronConfig`), ``inputs`` (frame, scales, classes,
edge radii, dynamics per kind: what the weights were trained on, checked on load),
``kinds``, ``th``/``tf``/``frame_dt_s``, ``samples`` and ``seed`` of the output rule,
``data_manifest_hash``, ``training`` and ``metrics``. Shipped at
``predictors/weights/trajectron/``.
"""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from predictors.base import FRAME_DT_S, KINDS, TF, TH, PredictorError
from predictors.grip.features import POS_SCALE_M, SPEED_SCALE_MPS
from predictors.trajectron.features import CLASSES, EDGE_RADIUS_M, FE, UNICYCLE_KINDS
from predictors.trajectron.model import TrajectronConfig, TrajectronNet, param_shapes
from predictors.trajectron.predictor import DEFAULT_SAMPLES, TrajectronPredictor

FORMAT_VERSION = 1
MODEL = "trajectron"
CONFIG = "config.json"
WEIGHTS = "weights.safetensors"
INPUTS = {
    "frame": "agent-centric: origin at the current position, x along the current heading",
    "pos_scale_m": POS_SCALE_M,
    "speed_scale_mps": SPEED_SCALE_MPS,
    "classes": list(CLASSES),
    "edge_radius_m": EDGE_RADIUS_M.tolist(),
    "edge_features": FE,
    "unicycle_kinds": list(UNICYCLE_KINDS),
}


def save_checkpoint(
    net: TrajectronNet,
    out_dir: Path | str,
    data_manifest_hash: str = "",
    training: dict | None = None,
    metrics: dict | None = None,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
) -> Path:
    """Write ``net`` to ``out_dir`` (created); returns the directory."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tensors = {name: t.detach().contiguous().clone() for name, t in net.state().items()}
    save_file(tensors, str(out / WEIGHTS))
    config = {
        "format_version": FORMAT_VERSION,
        "model": MODEL,
        "members": net.members,
        "arch": net.cfg.to_dict(),
        "inputs": INPUTS,
        "kinds": list(KINDS),
        "th": TH,
        "tf": TF,
        "frame_dt_s": FRAME_DT_S,
        "samples": samples,
        "seed": seed,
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
            f"{d}: no {CONFIG}; expected a checkpoint written by `predguard train --model "
            "trajectron`"
        )
    try:
        cfg = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise PredictorError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(cfg, dict):
        raise PredictorError(f"{path}: expected a JSON object")
    expect = {
        "format_version": FORMAT_VERSION,
        "model": MODEL,
        "kinds": list(KINDS),
        "th": TH,
        "tf": TF,
        "frame_dt_s": FRAME_DT_S,
        "inputs": INPUTS,
    }
    for key, want in expect.items():
        if cfg.get(key) != want:
            raise PredictorError(f"{path}: {key} is {cfg.get(key)!r}, this code expects {want!r}")
    for key in ("members", "samples"):
        if not isinstance(cfg.get(key), int) or cfg[key] < 1:
            raise PredictorError(f"{path}: {key} must be a positive integer, got {cfg.get(key)!r}")
    if not isinstance(cfg.get("seed"), int):
        raise PredictorError(f"{path}: seed must be an integer, got {cfg.get('seed')!r}")
    return cfg


def load_net(model_dir: Path | str) -> tuple[TrajectronNet, dict]:
    """The stacked network and config of a checkpoint directory."""
    d = Path(model_dir)
    cfg = read_config(d)
    known = {f.name for f in fields(TrajectronConfig)}
    arch = cfg.get("arch", {})
    if not isinstance(arch, dict) or set(arch) != known:
        arch_keys = sorted(arch) if isinstance(arch, dict) else arch
        raise PredictorError(f"{d / CONFIG}: arch keys {arch_keys} differ from {sorted(known)}")
    arch_cfg = TrajectronConfig(**arch)
    members = cfg["members"]
    try:
        tensors = load_file(str(d / WEIGHTS))
    except (FileNotFoundError, SafetensorError, OSError) as exc:
        raise PredictorError(f"{d / WEIGHTS}: cannot read safetensors weights ({exc})") from None
    shapes = {n: (members, *s) for n, s in param_shapes(arch_cfg).items()}
    if set(tensors) != set(shapes):
        missing, extra = sorted(set(shapes) - set(tensors)), sorted(set(tensors) - set(shapes))
        raise PredictorError(f"{d / WEIGHTS}: tensors missing {missing} / unexpected {extra}")
    for name, shape in shapes.items():
        if tuple(tensors[name].shape) != shape:
            raise PredictorError(
                f"{d / WEIGHTS}: tensor {name} has shape {tuple(tensors[name].shape)}, "
                f"the config implies {shape}"
            )
    net = TrajectronNet(arch_cfg, members)
    net.load_state({n: t.to(torch.float32) for n, t in tensors.items()})
    return net.eval(), cfg


def load_predictor(model_dir: Path | str) -> TrajectronPredictor:
    """A :class:`~predictors.base.Predictor` from a checkpoint directory."""
    net, cfg = load_net(model_dir)
    return TrajectronPredictor(net, samples=cfg["samples"], seed=cfg["seed"])
