"""Provenance: what produced an output, in every output (``run --json``, sweep cells, the
collect manifest, recordings).

:func:`provenance` returns one JSON-able dict:

- ``versions``: python and the packages that decide a result (:data:`PACKAGES`; ``"not
  installed"`` for a missing one);
- ``git_commit``: the commit of the source tree (``None`` outside a git checkout), and
  ``git_dirty``: uncommitted changes to tracked files (``None`` when unknown);
- ``inference``: the predictor's ``inference`` attribute (which code path ran its forward
  pass, e.g. ``torch`` or a native build); ``"unknown"`` when the predictor does not say,
  ``"none"`` without a predictor;
- ``scenario_sha256``: SHA-256 of the resolved scenario's canonical JSON (sorted keys, no
  whitespace, without the ``source`` path), so two outputs of the same scenario, shift and
  axes carry the same hash wherever the checkout is;
- ``weights_sha256``: SHA-256 per weight file of the model folder (``*.safetensors`` and
  ``config.json``, by name), ``{}`` for a predictor without weights;
- ``calibration_sha256``: SHA-256 of the ``calibration.json`` used, ``None`` if none.
"""

from __future__ import annotations

import functools
import hashlib
import json
import platform
import subprocess
from importlib import metadata
from pathlib import Path

from scenarios.spec import Scenario

PACKAGES = (
    "predguard",
    "numpy",
    "torch",
    "eclipse-sumo",
    "libsumo",
    "highway-env",
    "gymnasium",
    "rerun-sdk",
)
"""The distributions whose versions every output records."""

CONFIG = "config.json"
_REPO = Path(__file__).resolve().parents[2]


@functools.cache
def software_versions() -> dict[str, str]:
    """``python`` and each of :data:`PACKAGES` -> its version (``"not installed"``)."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


@functools.cache
def git_state() -> tuple[str | None, bool | None]:
    """``(commit, dirty)`` of the source tree, ``(None, None)`` when git or the checkout is
    missing. Dirty: a tracked file differs from the commit."""

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(
                ["git", "-C", str(_REPO), *args], capture_output=True, text=True, timeout=10
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if commit is None:
        return None, None
    status = git("status", "--porcelain", "--untracked-files=no")
    return commit, None if status is None else bool(status)


def scenario_sha256(scenario: Scenario) -> str:
    """SHA-256 (hex) of the scenario's canonical JSON, without ``source`` (the file it was
    read from says where the spec came from, not what is simulated: one preset hashes alike
    from every checkout)."""
    spec = scenario.model_dump(mode="json", exclude={"source"})
    text = json.dumps(spec, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def file_sha256(path: Path | str) -> str:
    """SHA-256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def weights_sha256(model_dir: Path | str | None) -> dict[str, str]:
    """File name -> SHA-256 of every weight file in ``model_dir`` (``{}`` for ``None``)."""
    if model_dir is None:
        return {}
    root = Path(model_dir)
    files = sorted(p for p in root.iterdir() if p.suffix == ".safetensors" or p.name == CONFIG)
    return {p.name: _cached_sha256(str(p.resolve()), p.stat().st_mtime_ns) for p in files}


@functools.lru_cache(maxsize=64)
def _cached_sha256(path: str, mtime_ns: int) -> str:
    return file_sha256(path)  # a sweep process hashes its weights once


def recording_properties(record: dict) -> dict[str, object]:
    """The static properties of a recording for a :func:`provenance` record: ``inference``
    on its own and the whole record as canonical JSON text under ``provenance``."""
    return {
        "inference": record["inference"],
        "provenance": json.dumps(record, sort_keys=True, separators=(",", ":")),
    }


def inference_of(predictor: object | None) -> str:
    """The predictor's ``inference`` attribute; ``"none"`` without a predictor."""
    if predictor is None:
        return "none"
    return str(getattr(predictor, "inference", "unknown"))


def provenance(
    scenario: Scenario,
    predictor: object | None = None,
    model_dir: Path | str | None = None,
    calibration_dir: Path | str | None = None,
) -> dict:
    """The provenance record of an output (see the module docstring).

    Args:
        scenario: the resolved scenario the output was produced from.
        predictor: the predictor (``None``: none ran, e.g. ``collect``).
        model_dir: the folder its weights were read from.
        calibration_dir: the folder whose ``calibration.json`` was used.
    """
    commit, dirty = git_state()
    cal = Path(calibration_dir) / "calibration.json" if calibration_dir is not None else None
    return {
        "versions": dict(software_versions()),
        "git_commit": commit,
        "git_dirty": dirty,
        "inference": inference_of(predictor),
        "scenario_sha256": scenario_sha256(scenario),
        "weights_sha256": weights_sha256(model_dir),
        "calibration_sha256": file_sha256(cal) if cal is not None and cal.is_file() else None,
    }
