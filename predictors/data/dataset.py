"""On-disk data sets of scene windows: the contract between ``predguard collect`` and training.

A data directory holds compressed ``.npz`` shards (never pickled) and one ``manifest.json``.
Each shard holds ``S`` scene windows, each window all agents of one scene at one time ``t``,
padded to the shard's largest agent count ``N``:

=================  ===================  =====================================================
array              shape, dtype         meaning
=================  ===================  =====================================================
``hist``           (S, N, TH, F) f32    observed history, world frame (see ``base``)
``valid``          (S, N, TH) bool      history frame observed
``kind``           (S, N) i8            index into ``KINDS``
``ids``            (S, N) i64           agent id in its episode
``agent_mask``     (S, N) bool          True for a real agent, False for padding
``future``         (S, N, TF, 2) f32    ground-truth future positions, world frame
``future_valid``   (S, N, TF) bool      future frame exists
``label``          (S, N) i8            maneuver label from the offline labeler, -1 unknown
``route_maneuver`` (S, N) i8            maneuver from the simulator's route, -1 unknown
``target``         (S, N) bool          a training/evaluation sample: full future and a label
``episode``        (S,) i32             episode index within the collection
``t_s``            (S,) f32             simulation time of the window's current frame
=================  ===================  =====================================================

The manifest lists the shards with their scene and sample counts and SHA-256, plus the
resolved scenario, shift level, seeds and software versions. :func:`load_dataset` checks
the shards against it and raises :class:`~predictors.base.PredictorError` with one line.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
import zlib
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from predictors.base import KINDS, MANEUVERS, TF, TH, F, PredictionInput, PredictorError

MANIFEST = "manifest.json"
SHARD_ARRAYS: tuple[str, ...] = (
    "hist",
    "valid",
    "kind",
    "ids",
    "agent_mask",
    "future",
    "future_valid",
    "label",
    "route_maneuver",
    "target",
    "episode",
    "t_s",
)


@dataclass(frozen=True)
class SceneWindows:
    """A batch of ``S`` scene windows padded to ``N`` agents; fields as in the module table."""

    hist: np.ndarray
    valid: np.ndarray
    kind: np.ndarray
    ids: np.ndarray
    agent_mask: np.ndarray
    future: np.ndarray
    future_valid: np.ndarray
    label: np.ndarray
    route_maneuver: np.ndarray
    target: np.ndarray
    episode: np.ndarray
    t_s: np.ndarray

    @property
    def num_scenes(self) -> int:
        return int(self.hist.shape[0])

    @property
    def num_samples(self) -> int:
        return int(self.target.sum())

    def validate(self) -> None:
        """Raise ``ValueError`` on inconsistent shapes."""
        s, n = self.agent_mask.shape
        expect = {
            "hist": (s, n, TH, F),
            "valid": (s, n, TH),
            "kind": (s, n),
            "ids": (s, n),
            "future": (s, n, TF, 2),
            "future_valid": (s, n, TF),
            "label": (s, n),
            "route_maneuver": (s, n),
            "target": (s, n),
            "episode": (s,),
            "t_s": (s,),
        }
        for name, shape in expect.items():
            got = getattr(self, name).shape
            if got != shape:
                raise ValueError(f"{name} must be {shape}, got {got}")

    def scene(self, i: int) -> PredictionInput:
        """Scene window ``i`` as a :class:`PredictionInput` of its real agents only."""
        m = self.agent_mask[i]
        return PredictionInput(
            hist=self.hist[i, m],
            valid=self.valid[i, m],
            kind=self.kind[i, m].astype(np.int64),
            ids=self.ids[i, m],
            t_s=float(self.t_s[i]),
        )

    def subset(self, scenes: np.ndarray) -> SceneWindows:
        """The windows at indices ``scenes`` (an index or boolean array over S)."""
        return SceneWindows(**{f.name: getattr(self, f.name)[scenes] for f in fields(self)})

    @staticmethod
    def concatenate(parts: list[SceneWindows]) -> SceneWindows:
        """Stack windows along S, padding the agent axis to the largest N."""
        if not parts:
            raise PredictorError("no scene windows to concatenate")
        n = max(p.agent_mask.shape[1] for p in parts)
        out = {}
        for f in fields(SceneWindows):
            arrays = []
            for p in parts:
                a = getattr(p, f.name)
                if a.ndim >= 2 and a.shape[1] != n:
                    pad = [(0, 0)] * a.ndim
                    pad[1] = (0, n - a.shape[1])
                    fill = -1 if f.name in ("label", "route_maneuver") else 0
                    a = np.pad(a, pad, constant_values=fill)
                arrays.append(a)
            out[f.name] = np.concatenate(arrays, axis=0)
        return SceneWindows(**out)


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_shard(path: Path, windows: SceneWindows) -> dict:
    """Write ``windows`` as a compressed shard; return its manifest entry."""
    windows.validate()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, **{name: getattr(windows, name) for name in SHARD_ARRAYS})
    tmp.replace(path)  # atomic: a shard on disk is always complete
    return {
        "file": path.name,
        "num_scenes": windows.num_scenes,
        "num_samples": windows.num_samples,
        "sha256": file_sha256(path),
    }


SHARD_DTYPES: dict[str, np.dtype] = {
    "hist": np.dtype(np.float32),
    "valid": np.dtype(bool),
    "kind": np.dtype(np.int8),
    "ids": np.dtype(np.int64),
    "agent_mask": np.dtype(bool),
    "future": np.dtype(np.float32),
    "future_valid": np.dtype(bool),
    "label": np.dtype(np.int8),
    "route_maneuver": np.dtype(np.int8),
    "target": np.dtype(bool),
    "episode": np.dtype(np.int32),
    "t_s": np.dtype(np.float32),
}
"""The documented dtype of every shard array; a shard's array must be of the same kind
(float, bool, integer) and is cast to it."""
MAX_SHARD_BYTES = 4 << 30
"""Largest uncompressed shard :func:`read_shard` inflates (a zip bomb stops here)."""


def _array(z, name: str, path: Path) -> np.ndarray:
    want = SHARD_DTYPES[name]
    info = z.zip.getinfo(f"{name}.npy") if hasattr(z, "zip") else None
    if info is not None and info.file_size > MAX_SHARD_BYTES:
        raise PredictorError(f"{path}: array {name} inflates to {info.file_size} bytes")
    a = z[name]
    if a.dtype.kind != want.kind and not (want.kind == "i" and a.dtype.kind == "u"):
        raise PredictorError(f"{path}: array {name} is {a.dtype}, expected {want}")
    if (
        want.kind == "i"
        and a.size
        and (a.min() < np.iinfo(want).min or a.max() > np.iinfo(want).max)
    ):
        raise PredictorError(f"{path}: array {name} has values outside {want}")
    return a.astype(want, copy=False)


def _check_values(w: SceneWindows, path: Path) -> None:
    """The invariants :func:`write_shard`'s callers keep, so that a corrupt shard cannot pass
    for data: codes in range, finite numbers where they count, targets that are samples."""
    n_kinds = len(KINDS)
    if w.kind.size and (w.kind.min() < 0 or w.kind.max() >= n_kinds):
        raise PredictorError(f"{path}: kind codes outside 0..{n_kinds - 1}")
    for name in ("label", "route_maneuver"):
        codes = getattr(w, name)
        if codes.size and (codes.min() < -1 or codes.max() >= len(MANEUVERS)):
            raise PredictorError(f"{path}: {name} codes outside -1..{len(MANEUVERS) - 1}")
    if not np.isfinite(w.t_s).all():
        raise PredictorError(f"{path}: t_s holds NaN or infinite times")
    seen = w.valid & w.agent_mask[:, :, None]
    if not np.isfinite(w.hist[seen]).all():
        raise PredictorError(f"{path}: hist holds NaN or infinite values in observed frames")
    known = w.future_valid & w.agent_mask[:, :, None]
    if not np.isfinite(w.future[known]).all():
        raise PredictorError(f"{path}: future holds NaN or infinite values in valid frames")
    bad = w.target & ~(w.agent_mask & w.future_valid.all(axis=-1) & (w.label >= 0))
    if bad.any():
        raise PredictorError(
            f"{path}: {int(bad.sum())} targets lack an agent, a full future or a label"
        )


def read_shard(path: Path) -> SceneWindows:
    """Read one shard (no pickle), checked: its arrays, their dtypes, shapes and invariants.

    Raises:
        PredictorError: one line for an unreadable, truncated or garbage file, a missing or
            object array, a wrong dtype or shape, or values no collection writes.
    """
    try:
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise PredictorError(f"{path}: a single .npy array, expected an .npz shard")
        with z:
            missing = [a for a in SHARD_ARRAYS if a not in z.files]
            if missing:
                raise PredictorError(f"{path}: shard lacks arrays {missing}")
            w = SceneWindows(**{name: _array(z, name, path) for name in SHARD_ARRAYS})
    except PredictorError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        reason = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise PredictorError(f"{path}: not a readable shard ({reason})") from None
    if w.agent_mask.ndim != 2:
        raise PredictorError(f"{path}: agent_mask must be (S, N), got {w.agent_mask.shape}")
    try:
        w.validate()
    except ValueError as exc:
        raise PredictorError(f"{path}: {exc}") from None
    _check_values(w, path)
    return w


def read_manifest(data_dir: Path) -> dict:
    """The manifest of a data directory, or one clear error.

    Its ``shards`` must be a list of entries, each with ``file`` (a file name inside
    ``data_dir``: no folders, no ``..``), non-negative integer ``num_scenes`` and
    ``num_samples`` and optionally ``sha256``.
    """
    path = Path(data_dir) / MANIFEST
    if not path.is_file():
        raise PredictorError(
            f"{data_dir}: no {MANIFEST}; is this a directory written by `predguard collect`?"
        )
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise PredictorError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except (OSError, UnicodeDecodeError, RecursionError) as exc:
        raise PredictorError(f"{path}: cannot read ({type(exc).__name__})") from None
    if not isinstance(manifest, dict):
        raise PredictorError(f"{path}: expected a JSON object, got {type(manifest).__name__}")
    shards = manifest.get("shards", [])
    if not isinstance(shards, list):
        raise PredictorError(f"{path}: shards must be a list")
    for i, entry in enumerate(shards):
        _check_entry(entry, f"{path}: shards[{i}]")
    return manifest


def _check_entry(entry: object, where: str) -> None:
    if not isinstance(entry, dict):
        raise PredictorError(f"{where}: expected an object with file, num_scenes, num_samples")
    name = entry.get("file")
    if not isinstance(name, str) or not name or Path(name).name != name or name in (".", ".."):
        raise PredictorError(
            f"{where}: file must be a file name inside the data folder, got {name!r}"
        )
    for key in ("num_scenes", "num_samples"):
        value = entry.get(key)
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise PredictorError(f"{where}: {key} must be a non-negative integer, got {value!r}")
    if "sha256" in entry and not isinstance(entry["sha256"], str):
        raise PredictorError(f"{where}: sha256 must be a string")


def manifest_hash(manifest: dict) -> str:
    """A stable hash of a manifest's shard list (recorded in checkpoints)."""
    shards = sorted((s["file"], s.get("sha256", "")) for s in manifest.get("shards", []))
    return hashlib.sha256(json.dumps(shards).encode()).hexdigest()[:16]


def load_dataset(data_dir: Path | str, verify_hash: bool = False) -> tuple[SceneWindows, dict]:
    """Load every shard of a data directory, checked against its manifest.

    Args:
        data_dir: directory with ``manifest.json`` and its shards.
        verify_hash: also check each shard's SHA-256 (slower on large sets).

    Returns:
        All windows concatenated, and the manifest.
    """
    data_dir = Path(data_dir)
    manifest = read_manifest(data_dir)
    shards = manifest.get("shards")
    if not shards:
        raise PredictorError(f"{data_dir}: the manifest lists no shards")
    parts = []
    for entry in shards:
        path = data_dir / entry["file"]
        if path.is_symlink() or not path.resolve().is_relative_to(data_dir.resolve()):
            raise PredictorError(f"{data_dir}: shard {entry['file']} lies outside the data folder")
        if not path.is_file():
            raise PredictorError(
                f"{data_dir}: shard {entry['file']} is in the manifest but not on disk"
            )
        if verify_hash and file_sha256(path) != entry.get("sha256"):
            raise PredictorError(f"{path}: SHA-256 does not match the manifest")
        w = read_shard(path)
        if w.num_scenes != entry["num_scenes"] or w.num_samples != entry["num_samples"]:
            raise PredictorError(
                f"{path}: holds {w.num_scenes} scenes / {w.num_samples} samples, "
                f"the manifest says {entry['num_scenes']} / {entry['num_samples']}"
            )
        parts.append(w)
    return SceneWindows.concatenate(parts), manifest
