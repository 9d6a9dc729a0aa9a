"""Checkpoints of the Trajectron++-style ensemble: ``weights.safetensors`` (stacked ``(K, ...)``
tensors) plus ``config.json``; nothing is pickled (the conventions of
:mod:`predictors.checkpoint`).

``config.json`` holds ``format_version``, ``model = "trajectron"``, ``members`` (K), ``arch``
(:class:`~predictors.trajectron.model.TrajectronConfig`), ``inputs`` (frame, scales, classes,
edge radii, dynamics per kind: what the weights were trained on, checked on load),
``kinds``, ``th``/``tf``/``frame_dt_s``, ``samples`` and ``seed`` of the output rule,
``data_manifest_hash``, ``training``, ``metrics`` and ``weights_sha256`` (checked at load when
present; the shipped weights predate it). Shipped at ``predictors/weights/trajectron/``.
"""

from __future__ import annotations

from pathlib import Path

from predictors.base import KINDS, PredictorError
from predictors.checkpoint import (
    CONFIG,
    checkpoint_config,
    expected_config,
    load_stacked,
    read_config_json,
    write_checkpoint,
)
from predictors.grip.features import POS_SCALE_M, SPEED_SCALE_MPS
from predictors.trajectron.features import CLASSES, EDGE_RADIUS_M, FE, UNICYCLE_KINDS
from predictors.trajectron.model import TrajectronConfig, TrajectronNet, param_shapes
from predictors.trajectron.predictor import DEFAULT_SAMPLES, TrajectronPredictor

FORMAT_VERSION = 1
MODEL = "trajectron"
INPUTS = {
    "frame": "agent-centric: origin at the current position, x along the current heading",
    "pos_scale_m": POS_SCALE_M,
    "speed_scale_mps": SPEED_SCALE_MPS,
    "classes": list(CLASSES),
    "edge_radius_m": EDGE_RADIUS_M.tolist(),
    "edge_features": FE,
    "unicycle_kinds": list(UNICYCLE_KINDS),
}
CONVENTIONS = {"inputs": INPUTS, "kinds": list(KINDS)}
"""What a checkpoint records of this code's inputs (written and checked on reading)."""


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
    config = checkpoint_config(
        net, FORMAT_VERSION, MODEL, CONVENTIONS, data_manifest_hash, training, metrics,
        output_rule={"samples": samples, "seed": seed},
    )  # fmt: skip
    return write_checkpoint(net, out_dir, config)


def read_config(model_dir: Path | str) -> dict:
    """``config.json`` of a checkpoint, checked against this code; one-line errors."""
    expect = expected_config(FORMAT_VERSION, MODEL, CONVENTIONS)
    cfg = read_config_json(model_dir, expect, "`predguard train --model trajectron`")
    path = Path(model_dir) / CONFIG
    if not isinstance(cfg.get("samples"), int) or cfg["samples"] < 1:
        raise PredictorError(
            f"{path}: samples must be a positive integer, got {cfg.get('samples')!r}"
        )
    if not isinstance(cfg.get("seed"), int):
        raise PredictorError(f"{path}: seed must be an integer, got {cfg.get('seed')!r}")
    return cfg


def load_net(model_dir: Path | str) -> tuple[TrajectronNet, dict]:
    """The stacked network and config of a checkpoint directory (one-line errors, as
    :func:`predictors.checkpoint.read_weights`)."""
    cfg = read_config(model_dir)
    return load_stacked(model_dir, cfg, TrajectronConfig, TrajectronNet, param_shapes), cfg


def load_predictor(model_dir: Path | str) -> TrajectronPredictor:
    """A :class:`~predictors.base.Predictor` from a checkpoint directory."""
    net, cfg = load_net(model_dir)
    return TrajectronPredictor(net, samples=cfg["samples"], seed=cfg["seed"])
