"""Corrupted artefacts (issue 14, items 5 and 9): data sets and checkpoints broken one way each.

:func:`dataset_corruptions` and :func:`checkpoint_corruptions` yield ``(why, mutate)`` pairs;
``mutate(folder)`` breaks a copy of a good data directory or checkpoint in place: truncated,
empty, garbage or bit-flipped files, object arrays, wrong shapes or dtypes, NaN/Inf values,
out-of-range codes, manifests with wrong counts, types or paths outside the folder, configs
of the wrong JSON type or sizes, NaN/Inf weights. :func:`outcome` loads the result and
classifies it: ``clean`` (one-line PredictorError), ``same`` (loaded and equal to the
original: a harmless change such as a flipped zip timestamp), ``wrong`` (loaded but
different: silently wrong), ``crash`` (any other exception). Shared by
``tests/predictors/data/test_corrupt_artefacts.py`` and ``bench/bench_bad_inputs.py``.
"""

from __future__ import annotations

import json
import random
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from predictors.base import PredictorError
from predictors.data.dataset import MANIFEST, SHARD_ARRAYS, load_dataset

Mutate = Callable[[Path], None]


def _shards(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.npz"))


def _rewrite_array(name: str, change: Callable[[np.ndarray], np.ndarray]) -> Mutate:
    def mutate(folder: Path) -> None:
        shard = _shards(folder)[0]
        with np.load(shard) as z:
            arrays = {k: z[k] for k in z.files}
        arrays[name] = change(arrays[name])
        np.savez_compressed(shard, **arrays)

    return mutate


def _with_array(name: str, value: Callable[[np.ndarray], np.ndarray]) -> Mutate:
    return _rewrite_array(name, value)


def _manifest(change: Callable[[dict], object]) -> Mutate:
    def mutate(folder: Path) -> None:
        path = folder / MANIFEST
        path.write_text(json.dumps(change(json.loads(path.read_text()))))

    return mutate


def _bytes(change: Callable[[bytes, random.Random], bytes], rng: random.Random, which="shard"):
    def mutate(folder: Path) -> None:
        path = _shards(folder)[0] if which == "shard" else folder / which
        path.write_bytes(change(path.read_bytes(), rng))

    return mutate


def _flip(data: bytes, rng: random.Random) -> bytes:
    b = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        i = rng.randrange(len(b))
        b[i] ^= 1 << rng.randrange(8)
    return bytes(b)


def _entry(change: Callable[[dict], None]) -> Callable[[dict], dict]:
    def apply(manifest: dict) -> dict:
        change(manifest["shards"][0])
        return manifest

    return apply


def _nan_at_valid(name: str, mask: str) -> Mutate:
    def mutate(folder: Path) -> None:
        shard = _shards(folder)[0]
        with np.load(shard) as z:
            arrays = {k: z[k] for k in z.files}
        idx = np.argwhere(arrays[mask] & arrays["agent_mask"][..., None])[0]
        arrays[name][tuple(idx)] = np.nan
        np.savez_compressed(shard, **arrays)

    return mutate


def dataset_corruptions(count: int, seed: int = 0) -> Iterator[tuple[str, Mutate]]:
    """``count`` corruptions of a data directory: the fixed kinds once, then random byte
    faults (truncation, flips, garbage) to fill up."""
    rng = random.Random(seed)
    fixed: list[tuple[str, Mutate]] = [
        ("empty shard", _bytes(lambda d, r: b"", rng)),
        ("garbage shard", _bytes(lambda d, r: bytes(r.randrange(256) for _ in range(500)), rng)),
        (
            "npy instead of npz",
            lambda f: (
                np.save(_shards(f)[0].with_suffix(""), np.zeros(3))
                or _shards(f)[0].write_bytes(_shards(f)[0].with_suffix(".npy").read_bytes())
            ),
        ),
        ("object array", _with_array("hist", lambda a: np.array([object()] * 3, dtype=object))),
        ("hist wrong shape", _with_array("hist", lambda a: a[..., :2])),
        ("hist as integers", _with_array("hist", lambda a: a.astype(np.int32))),
        ("hist as strings", _with_array("hist", lambda a: a.astype(str))),
        ("kind as floats", _with_array("kind", lambda a: a.astype(np.float32) + 0.5)),
        ("label out of range", _with_array("label", lambda a: np.full_like(a, 9))),
        ("kind out of range", _with_array("kind", lambda a: np.full_like(a, 17))),
        ("ids overflow", _with_array("ids", lambda a: a.astype(np.float64) * 1e30)),
        ("t_s NaN", _with_array("t_s", lambda a: np.full_like(a, np.nan))),
        (
            "target without label",
            lambda f: _rewrite_array("label", lambda a: np.full_like(a, -1))(f),
        ),
        ("future NaN in a valid frame", _nan_at_valid("future", "future_valid")),
        ("hist NaN in an observed frame", _nan_at_valid("hist", "valid")),
        ("episode 2-D", _with_array("episode", lambda a: a[:, None])),
        ("agent_mask 1-D", _with_array("agent_mask", lambda a: a[:, 0])),
        ("array missing", lambda f: _drop_array(f, "future")),
        ("manifest: not JSON", lambda f: (f / MANIFEST).write_text("{not json")),
        ("manifest: empty", lambda f: (f / MANIFEST).write_text("")),
        ("manifest: a list", _manifest(lambda m: [m])),
        ("manifest: a string", _manifest(lambda m: "shards")),
        ("manifest: shards a dict", _manifest(lambda m: {**m, "shards": {"a": 1}})),
        ("manifest: shards of strings", _manifest(lambda m: {**m, "shards": ["x.npz"]})),
        ("manifest: no shards", _manifest(lambda m: {**m, "shards": []})),
        ("manifest: ../ path", _manifest(_entry(lambda e: e.update(file="../" + e["file"])))),
        ("manifest: absolute path", _manifest(_entry(lambda e: e.update(file="/etc/passwd")))),
        ("manifest: folder path", _manifest(_entry(lambda e: e.update(file="sub/" + e["file"])))),
        ("manifest: file a number", _manifest(_entry(lambda e: e.update(file=3)))),
        ("manifest: file missing", _manifest(_entry(lambda e: e.pop("file")))),
        ("manifest: counts missing", _manifest(_entry(lambda e: e.pop("num_scenes")))),
        (
            "manifest: wrong scenes",
            _manifest(_entry(lambda e: e.update(num_scenes=e["num_scenes"] + 1))),
        ),
        ("manifest: wrong samples", _manifest(_entry(lambda e: e.update(num_samples=0)))),
        ("manifest: counts strings", _manifest(_entry(lambda e: e.update(num_scenes="3")))),
        ("manifest: counts booleans", _manifest(_entry(lambda e: e.update(num_samples=True)))),
        ("manifest: negative count", _manifest(_entry(lambda e: e.update(num_scenes=-1)))),
        ("manifest: sha256 a number", _manifest(_entry(lambda e: e.update(sha256=1)))),
        (
            "manifest: deep nesting",
            lambda f: (f / MANIFEST).write_text("[" * 100000 + "]" * 100000),
        ),
        ("shard is a symlink outside", _symlink_out),
    ]
    yield from fixed[:count]
    for i in range(max(0, count - len(fixed))):
        kind = i % 3
        if kind == 0:
            yield "truncated shard", _bytes(lambda d, r: d[: r.randrange(len(d))], rng)
        elif kind == 1:
            yield "bit flips in a shard", _bytes(_flip, rng)
        else:
            yield "bit flips in the manifest", _bytes(_flip, rng, MANIFEST)


def _drop_array(folder: Path, name: str) -> None:
    shard = _shards(folder)[0]
    with np.load(shard) as z:
        arrays = {k: z[k] for k in z.files if k != name}
    np.savez_compressed(shard, **arrays)


def _symlink_out(folder: Path) -> None:
    shard = _shards(folder)[0]
    outside = folder.parent / f"outside_{folder.name}.npz"
    outside.write_bytes(shard.read_bytes())
    shard.unlink()
    shard.symlink_to(outside)


def windows_equal(a, b) -> bool:
    return all(
        np.array_equal(getattr(a, n), getattr(b, n), equal_nan=getattr(a, n).dtype.kind == "f")
        for n in SHARD_ARRAYS
    )


def dataset_outcome(folder: Path, original) -> str:
    """``clean``, ``same``, ``wrong`` or ``crash`` for loading ``folder`` (see module doc)."""
    try:
        windows, _ = load_dataset(folder)
    except PredictorError as exc:
        return "clean" if "\n" not in str(exc) else "crash"
    except Exception:  # noqa: BLE001 - any other exception is what we count
        return "crash"
    return "same" if windows_equal(windows, original) else "wrong"


# ----------------------------------------------------------------------------- checkpoints
def _config(change: Callable[[dict], object]) -> Mutate:
    def mutate(folder: Path) -> None:
        path = folder / "config.json"
        path.write_text(json.dumps(change(json.loads(path.read_text()))))

    return mutate


def _tensor(change: Callable[[dict], None], rehash: bool = True) -> Mutate:
    """Rewrite the weights through safetensors; ``rehash`` keeps config.json's hash in step,
    so that only the content check can catch the change."""

    def mutate(folder: Path) -> None:
        from safetensors.torch import load_file, save_file

        from predictors.data.dataset import file_sha256

        tensors = load_file(str(folder / "weights.safetensors"))
        change(tensors)
        save_file(tensors, str(folder / "weights.safetensors"))
        if rehash:
            cfg = json.loads((folder / "config.json").read_text())
            cfg["weights_sha256"] = file_sha256(folder / "weights.safetensors")
            (folder / "config.json").write_text(json.dumps(cfg))

    return mutate


def _set_first(value: float) -> Callable[[dict], None]:
    def change(tensors: dict) -> None:
        name = sorted(tensors)[0]
        tensors[name] = tensors[name].clone()
        tensors[name].view(-1)[0] = value

    return change


def _arch(key: str, value) -> Mutate:
    return _config(lambda c: {**c, "arch": {**c["arch"], key: value}})


def checkpoint_corruptions(count: int, seed: int = 0) -> Iterator[tuple[str, Mutate]]:
    """``count`` corruptions of a checkpoint folder (fixed kinds, then random byte faults)."""
    import torch

    rng = random.Random(seed)
    w = "weights.safetensors"
    fixed: list[tuple[str, Mutate]] = [
        ("NaN weight", _tensor(_set_first(float("nan")))),
        ("Inf weight", _tensor(_set_first(float("inf")))),
        ("-Inf weight", _tensor(_set_first(float("-inf")))),
        (
            "integer tensor",
            _tensor(lambda t: t.update({sorted(t)[0]: t[sorted(t)[0]].to(torch.int32)})),
        ),
        ("tensor missing", _tensor(lambda t: t.pop(sorted(t)[0]))),
        ("extra tensor", _tensor(lambda t: t.update(extra=torch.zeros(3)))),
        ("wrong shape", _tensor(lambda t: t.update({sorted(t)[0]: torch.zeros(1)}))),
        ("weights empty", _bytes(lambda d, r: b"", rng, w)),
        (
            "weights garbage",
            _bytes(lambda d, r: bytes(r.randrange(256) for _ in range(300)), rng, w),
        ),
        ("weights missing", lambda f: (f / w).unlink()),
        ("config not JSON", lambda f: (f / "config.json").write_text("{")),
        ("config empty", lambda f: (f / "config.json").write_text("")),
        ("config a list", _config(lambda c: [c])),
        ("config a string", _config(lambda c: "grip")),
        ("config null", _config(lambda c: None)),
        ("config a number", _config(lambda c: 5)),
        ("members a string", _config(lambda c: {**c, "members": str(c["members"])})),
        ("members a boolean", _config(lambda c: {**c, "members": True})),
        ("members 0", _config(lambda c: {**c, "members": 0})),
        ("members huge", _config(lambda c: {**c, "members": 10**9})),
        ("members float", _config(lambda c: {**c, "members": float(c["members"])})),
        ("members off by one", _config(lambda c: {**c, "members": c["members"] + 1})),
        ("arch a list", _config(lambda c: {**c, "arch": [1, 2]})),
        ("arch key missing", _config(lambda c: {**c, "arch": dict(list(c["arch"].items())[1:])})),
        ("arch extra key", _arch("bogus", 1)),
        ("hidden a string", _arch("hidden", "16")),
        ("hidden 0", _arch("hidden", 0)),
        ("hidden huge", _arch("hidden", 10**9)),
        ("hidden fraction", _arch("hidden", 16.5)),
        ("blocks negative", _arch("blocks", -1)),
        (
            "radius NaN",
            lambda f: (f / "config.json").write_text(
                (f / "config.json").read_text().replace('"radius_m": 30.0', '"radius_m": NaN')
            ),
        ),
        ("radius a string", _arch("radius_m", "30")),
        ("model unknown", _config(lambda c: {**c, "model": "bogus"})),
        ("format version", _config(lambda c: {**c, "format_version": 99})),
        ("kinds changed", _config(lambda c: {**c, "kinds": ["car"]})),
        ("horizon changed", _config(lambda c: {**c, "tf": 12})),
        ("weights hash wrong", _config(lambda c: {**c, "weights_sha256": "0" * 64})),
    ]
    yield from fixed[:count]
    for i in range(max(0, count - len(fixed))):
        if i % 2 == 0:
            yield "truncated weights", _bytes(lambda d, r: d[: r.randrange(len(d))], rng, w)
        else:
            yield "bit flips in the weights", _bytes(_flip, rng, w)


def checkpoint_outcome(
    folder: Path, original_state: dict, load: Callable[[Path], tuple] | None = None
) -> str:
    """``clean``, ``same``, ``wrong`` or ``crash`` for loading the checkpoint in ``folder``
    with ``load`` (a family's ``load_net``; default GRIP+++'s)."""
    import torch

    from predictors.checkpoint import load_net

    try:
        net, _ = (load or load_net)(folder)
    except PredictorError as exc:
        return "clean" if "\n" not in str(exc) else "crash"
    except Exception:  # noqa: BLE001
        return "crash"
    state = net.state()
    same = set(state) == set(original_state) and all(
        torch.equal(state[k], original_state[k]) for k in state
    )
    return "same" if same else "wrong"
