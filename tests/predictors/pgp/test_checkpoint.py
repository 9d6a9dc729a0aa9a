"""PGP checkpoints on the shared format: corrupted copies are one-line PredictorErrors,
never a traceback and never a network other than the one written (as GRIP+++'s,
tests/predictors/data/test_corrupt_artefacts.py)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch

from predictors.base import PredictorError
from predictors.pgp.checkpoint import load_net, load_predictor, save_checkpoint
from predictors.pgp.model import PGPConfig, PGPNet
from tests.predictors.data.corruptions import (
    _set_first,
    _tensor,
    checkpoint_corruptions,
    checkpoint_outcome,
)

TINY = PGPConfig(
    hidden=8, decoder_hidden=8, latent=3, max_nodes=8, max_hops=2, samples=10, clusters=3
)
COUNT = 80


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("pgp_ckpt") / "good"
    save_checkpoint(PGPNet(TINY, 2, seeds=[1, 2]), folder, data_manifest_hash="abc")
    return folder


def _copy(good: Path, tmp_path: Path, name: str) -> Path:
    folder = tmp_path / name
    shutil.copytree(good, folder)
    return folder


def test_corrupt_checkpoints(good: Path, tmp_path: Path) -> None:
    original = {k: v.clone() for k, v in load_net(good)[0].state().items()}
    results: dict[str, list[str]] = {}
    for i, (why, mutate) in enumerate(checkpoint_corruptions(COUNT, seed=5)):
        folder = _copy(good, tmp_path, f"c{i}")
        mutate(folder)
        results.setdefault(checkpoint_outcome(folder, original, load_net), []).append(why)
    assert not results.get("crash"), results.get("crash")
    assert not results.get("wrong"), results.get("wrong")
    assert len(results.get("clean", [])) >= COUNT * 0.9


def _rewrite_config(folder: Path, change) -> None:
    path = folder / "config.json"
    path.write_text(change(path.read_text()))


def _truncate(folder: Path) -> None:
    path = folder / "weights.safetensors"
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _json(change):
    return lambda text: json.dumps(change(json.loads(text)))


CASES = [
    ("truncated weights", _truncate, "cannot read safetensors weights"),
    ("weights missing", lambda f: (f / "weights.safetensors").unlink(), "cannot read safetensors"),
    (
        "tensor of another shape",
        _tensor(lambda t: t.update({sorted(t)[0]: torch.zeros(2, 1)})),
        "config implies",
    ),
    (
        "arch of another width",
        lambda f: _rewrite_config(f, _json(lambda c: {**c, "arch": {**c["arch"], "hidden": 9}})),
        "config implies",
    ),
    ("NaN weight with a matching hash", _tensor(_set_first(float("nan"))), "NaN or infinite"),
    ("config not JSON", lambda f: (f / "config.json").write_text("{"), "not valid JSON"),
    ("config a list", lambda f: _rewrite_config(f, _json(lambda c: [c])), "a JSON object"),
    (
        "neighbour radius NaN",
        lambda f: _rewrite_config(
            f, lambda t: t.replace('"neighbour_radius_m": 30.0', '"neighbour_radius_m": NaN')
        ),
        "arch.neighbour_radius_m",
    ),
    (
        "no samples",
        lambda f: _rewrite_config(f, _json(lambda c: {**c, "arch": {**c["arch"], "samples": 0}})),
        "arch.samples",
    ),
    (
        "members huge",
        lambda f: _rewrite_config(f, _json(lambda c: {**c, "members": 10**9})),
        "members must be an integer",
    ),
    (
        "another family's model",
        lambda f: _rewrite_config(f, _json(lambda c: {**c, "model": "trajectron"})),
        "model is 'trajectron'",
    ),
    (
        "weights hash wrong",
        lambda f: _rewrite_config(f, _json(lambda c: {**c, "weights_sha256": "0" * 64})),
        "SHA-256 differs",
    ),
]


@pytest.mark.parametrize(("why", "mutate", "words"), CASES, ids=[c[0] for c in CASES])
def test_each_corruption_is_one_line_naming_it(good, tmp_path, why, mutate, words) -> None:
    folder = _copy(good, tmp_path, "bad")
    mutate(folder)
    with pytest.raises(PredictorError) as err:
        load_predictor(folder)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_a_new_checkpoint_has_the_shipped_layout(good: Path) -> None:
    """The shipped checkpoint (written by save_checkpoint, hash first) and a new one have the
    same keys in the same order."""
    from predictors.registry import default_weights_root

    cfg = json.loads((good / "config.json").read_text())
    shipped = json.loads((default_weights_root() / "pgp" / "config.json").read_text())
    assert list(cfg) == list(shipped) and list(cfg)[0] == "weights_sha256"
    assert cfg["model"] == shipped["model"] and cfg["data_manifest_hash"] == "abc"
    net, _ = load_net(good)
    assert all(
        torch.equal(net.state()[n], t) for n, t in PGPNet(TINY, 2, seeds=[1, 2]).state().items()
    )
