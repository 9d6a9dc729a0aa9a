"""Checkpoints of the PGP-style ensemble: ``weights.safetensors`` (stacked ``(K, ...)``
tensors) plus ``config.json``; nothing is pickled (the shared format of
:mod:`predictors.checkpoint`: a truncated or garbage file, wrong tensor names, shapes or
dtypes, NaN or infinite weights, sizes out of bounds, a mistyped config or a
``weights_sha256`` that differs are each one line of :class:`~predictors.base.PredictorError`).

``config.json`` holds ``format_version``, ``model = "pgp_ensemble"``, ``members`` (K),
``arch`` (:class:`~predictors.pgp.model.PGPConfig`, including the output rule's ``samples``
and ``clusters``), ``kinds``, ``th``/``tf``/``frame_dt_s``, ``data_manifest_hash``,
``training`` (the :class:`~predictors.pgp.train.TrainConfig`), ``metrics`` and
``weights_sha256`` (checked at load when present; the shipped weights,
``predictors/weights/pgp/``, carry it since their 12-17 evening retrain, and a checkpoint
written without it still loads). The checkpoint holds no map: the weights fit any SUMO
network, and :func:`load_predictor` binds one when given.
"""

from __future__ import annotations

from pathlib import Path

from predictors.base import KINDS, PredictorError
from predictors.checkpoint import (
    checkpoint_config,
    expected_config,
    load_stacked,
    read_config_json,
    write_checkpoint,
)
from predictors.pgp.model import PGPConfig, PGPNet, param_shapes
from predictors.pgp.predictor import PGPPredictor

FORMAT_VERSION = 1
MODEL = "pgp_ensemble"
CONVENTIONS = {"kinds": list(KINDS)}


def save_checkpoint(
    net: PGPNet,
    out_dir: Path | str,
    data_manifest_hash: str = "",
    training: dict | None = None,
    metrics: dict | None = None,
) -> Path:
    """Write ``net`` to ``out_dir`` (created); returns the directory."""
    config = checkpoint_config(
        net, FORMAT_VERSION, MODEL, CONVENTIONS, data_manifest_hash, training, metrics
    )
    return write_checkpoint(net, out_dir, config)


def read_config(model_dir: Path | str) -> dict:
    """``config.json`` of a PGP checkpoint, checked against this code; one-line errors."""
    expect = expected_config(FORMAT_VERSION, MODEL, CONVENTIONS)
    return read_config_json(model_dir, expect, "`predguard train --model pgp`")


def load_net(model_dir: Path | str) -> tuple[PGPNet, dict]:
    """The stacked network and config of a PGP checkpoint directory.

    Raises:
        PredictorError: one line (see the module docstring).
    """
    cfg = read_config(model_dir)
    return load_stacked(model_dir, cfg, PGPConfig, PGPNet, param_shapes), cfg


def load_predictor(
    model_dir: Path | str | None, net_file: Path | str | None = None
) -> PGPPredictor:
    """A :class:`PGPPredictor` from a checkpoint, bound to the SUMO network ``net_file`` when
    given (else unbound: it refuses to predict until ``for_network``); the registry's entry
    point of family ``pgp``.

    Raises:
        PredictorError: no folder, or one line from :func:`load_net`.
    """
    if model_dir is None:
        raise PredictorError("the pgp predictor needs a checkpoint folder")
    net, _ = load_net(model_dir)
    pred = PGPPredictor(net)
    return pred.for_network(net_file) if net_file is not None else pred
