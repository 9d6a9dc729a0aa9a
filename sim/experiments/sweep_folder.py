"""What a sweep folder is for: ``OUT/sweep.json`` and the check that a resume matches it.

The manifest names what the cells are computed from (:data:`IDENTITY`: the scenario and its
resolved SHA-256 at each level, the predictor, the weights' and the calibration's SHA-256, the
episode overrides, the code version); resuming into a folder of another sweep, or of cells
without a manifest, is refused with :class:`SweepFolderMismatch`.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from sim.errors import SimError
from sim.experiments.spec import RunSpec
from sim.experiments.sweep_cells import CELLS_DIR, jsonable, level_text


class SweepFolderMismatch(SimError):
    """``--out`` holds cells of another sweep (or of unknown origin): refused, not reused."""


SWEEP_MANIFEST = "sweep.json"
IDENTITY = (
    "scenario",
    "shift_axes",
    "predictor",
    "predict_every",
    "overrides",
    "weights_sha256",
    "calibration_sha256",
    "code",
    "end_after_cleared_s",
)
"""What a sweep folder is for: a resume must match on every one (levels, seeds and policies
may differ: cells are keyed by them)."""


def sweep_manifest(spec: RunSpec, levels: Sequence[float], parts) -> dict:
    """What the cells of this sweep are computed from: the spec, the SHA-256 of the resolved
    scenario at each level, of the weights and of the calibration, and the code version."""
    from sim.experiments.provenance import (
        file_sha256,
        git_state,
        scenario_sha256,
        software_versions,
        weights_sha256,
    )

    cal = (
        None if parts.calibration_dir is None else Path(parts.calibration_dir) / "calibration.json"
    )
    return {
        "scenario": spec.scenario,
        "shift_axes": None if spec.shift_axes is None else list(spec.shift_axes),
        "predictor": spec.predictor,
        "predict_every": spec.predict_every,
        "overrides": dict(spec.overrides),
        "end_after_cleared_s": spec.end_after_cleared_s,
        "weights_sha256": weights_sha256(parts.model_dir),
        "calibration_sha256": file_sha256(cal) if cal is not None and cal.is_file() else None,
        "code": {"predguard": software_versions()["predguard"], "git_commit": git_state()[0]},
        "scenario_sha256": {
            level_text(float(lv)): scenario_sha256(spec.scenario_at(float(lv))) for lv in levels
        },
    }


def _short(value: object) -> str:
    text = json.dumps(value, sort_keys=True)
    return text if len(text) <= 60 else text[:57] + "..."


def claim_folder(out: Path, manifest: dict) -> None:
    """Write ``out/sweep.json``, or check that the sweep already in ``out`` is this one.

    Raises:
        SweepFolderMismatch: the folder holds cells of a sweep with another scenario (at a shared
            level), predictor, weights, calibration, episode overrides or code version, or
            cells without a ``sweep.json`` (their origin is unknown).
    """
    path = out / SWEEP_MANIFEST
    has_cells = (out / CELLS_DIR).is_dir() and any((out / CELLS_DIR).glob("*.json"))
    if path.is_file():
        try:
            old = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, ValueError):
            old = None
        if not isinstance(old, dict):
            raise SweepFolderMismatch(
                f"{path} is unreadable; cannot tell what its cells are (use a new --out)"
            )
        for key in IDENTITY:
            if old.get(key) != manifest[key]:
                raise SweepFolderMismatch(
                    f"{out} holds a sweep with another {key} ({_short(old.get(key))}, now "
                    f"{_short(manifest[key])}); use a new --out to keep both"
                )
        old_levels = (
            old.get("scenario_sha256") if isinstance(old.get("scenario_sha256"), dict) else {}
        )
        for level, sha in manifest["scenario_sha256"].items():
            if level in old_levels and old_levels[level] != sha:
                raise SweepFolderMismatch(
                    f"{out} holds a sweep of another resolved scenario at level {level} "
                    "(its SHA-256 differs); use a new --out to keep both"
                )
        manifest = {**manifest, "scenario_sha256": {**old_levels, **manifest["scenario_sha256"]}}
    elif has_cells:
        raise SweepFolderMismatch(
            f"{out} holds cells but no {SWEEP_MANIFEST} (an older predguard's sweep?), so "
            "what they were computed from is unknown; use a new --out"
        )
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(jsonable(manifest), indent=1, sort_keys=True))
    tmp.replace(path)
