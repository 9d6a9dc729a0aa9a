"""Load a scenario TOML file into a validated :class:`~scenarios.spec.Scenario`.

Every problem (missing file, TOML syntax, unknown key, wrong type, out-of-range or
non-finite value, nesting deeper than :data:`MAX_DEPTH`, an empty file or one without
``backend``, bad ``[shift]`` target) is a :class:`~scenarios.errors.ScenarioError` with one
line::

    scenarios/presets/x.toml: behavior.sigma: expected a number between 0 and 1, got 1.5
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from scenarios.errors import ScenarioError
from scenarios.schema import HIDDEN_TOP_KEYS, ValidationError, describe_error, validate_strict
from scenarios.shift import apply_shift, check_axes, check_level, moved_axes
from scenarios.spec import SHIFT_AXES, NetworkType, Scenario

PRESETS_DIR = Path(__file__).resolve().parent / "presets"


def preset_names() -> list[str]:
    """Names of the shipped presets (``scenarios/presets/NAME.toml``)."""
    return sorted(p.stem for p in PRESETS_DIR.glob("*.toml"))


def preset_path(name: str) -> Path:
    """Absolute path of a shipped preset, by name (``sumo_cross`` or ``sumo_cross.toml``)."""
    path = PRESETS_DIR / (name if name.endswith(".toml") else f"{name}.toml")
    if not path.is_file():
        raise ScenarioError(
            f"preset '{name}': no such preset (expected one of: {', '.join(preset_names())})"
        )
    return path


def parse_axes(text: str | None) -> tuple[str, ...] | None:
    """Parse ``--shift-axes a,b`` into axis names; ``None`` or ``""`` means all axes."""
    if text is None or not text.strip():
        return None
    names = [part.strip() for part in text.split(",") if part.strip()]
    try:
        return check_axes(names)
    except ScenarioError as exc:
        raise ScenarioError(str(exc).replace("shift axes:", "--shift-axes:", 1)) from None


def _find(path: str | Path) -> Path:
    path = Path(path)
    if path.is_file():
        return path
    bare = path.parent == Path(".") and path.suffix in ("", ".toml")
    if bare and (PRESETS_DIR / f"{path.stem}.toml").is_file():
        return PRESETS_DIR / f"{path.stem}.toml"  # a preset given by name
    if path.is_dir():
        raise ScenarioError(f"{path}: is a directory, expected a scenario .toml file")
    raise ScenarioError(
        f"{path}: no such file (nor a preset of that name; presets: {', '.join(preset_names())})"
    )


MAX_FILE_BYTES = 1_000_000
"""A scenario file is a few kB; anything this large is not one."""
MAX_DEPTH = 8
"""Deepest nesting of tables and lists a scenario file may have (the spec needs 5:
``shift.signals.network.signals.cycle_s``)."""


def _depth(value: Any) -> int:
    """Nesting depth of tables and lists, iteratively (no RecursionError on hostile input)."""
    deepest, stack = 0, [(value, 0)]
    while stack:
        item, depth = stack.pop()
        deepest = max(deepest, depth)
        if depth > MAX_DEPTH:
            break
        children = (
            item.values() if isinstance(item, dict) else item if isinstance(item, list) else ()
        )
        stack.extend((child, depth + 1) for child in children)
    return deepest


def _read(path: Path) -> dict[str, Any]:
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise ScenarioError(f"{path}: larger than {MAX_FILE_BYTES} bytes; not a scenario file")
        with path.open("rb") as handle:
            tree = tomllib.load(handle)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: TOML syntax error: {' '.join(str(exc).split())}") from None
    except RecursionError:
        raise ScenarioError(f"{path}: nested deeper than {MAX_DEPTH} levels") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read: {exc}") from None
    if _depth(tree) > MAX_DEPTH:
        raise ScenarioError(f"{path}: nested deeper than {MAX_DEPTH} levels")
    if not tree:
        raise ScenarioError(
            f"{path}: empty scenario file (it needs at least backend = 'sumo' or 'highway')"
        )
    if "backend" not in tree:
        raise ScenarioError(
            f"{path}: backend: missing required key (expected 'sumo' or 'highway'; every "
            "other key may be omitted and takes its default)"
        )
    return tree


def _resolve_sumocfg(tree: dict[str, Any], base_dir: Path) -> None:
    network = tree.get("network")
    if isinstance(network, dict) and isinstance(network.get("sumocfg"), str):
        network["sumocfg"] = str((base_dir / network["sumocfg"]).resolve())


def _validate(tree: dict[str, Any], found: Path) -> Scenario:
    tree = dict(tree)
    tree.setdefault("source", str(found.resolve()))
    _resolve_sumocfg(tree, found.resolve().parent)
    try:
        return validate_strict(Scenario, tree)
    except ValidationError as exc:
        raise ScenarioError(describe_error(Scenario, exc.errors()[0])) from None


def load_scenario(
    path: str | Path, shift_level: float = 0.0, shift_axes: Sequence[str] | None = None
) -> Scenario:
    """Load, shift and validate a scenario file.

    Args:
        path: a ``.toml`` file, or the bare name of a shipped preset (``sumo_cross``).
        shift_level: the shift dial in [0, 1] (0: the file's base values).
        shift_axes: the axes that move (:data:`scenarios.spec.SHIFT_AXES`); ``None``: all.
    Returns:
        The frozen scenario, with ``shift_level``, ``shift_axes`` (the axes that moved),
        ``source`` (absolute path of the file) and ``network.sumocfg`` made absolute.
    Raises:
        ScenarioError: one line ``FILE: dotted.key: what was expected, got what``.
    """
    where = Path(path)
    try:
        found = _find(path)
        where = where if where.is_file() else found  # a preset given by name
        tree = _read(found)
        for key in HIDDEN_TOP_KEYS:
            if key in tree:
                raise ScenarioError(
                    f"{key}: set by the loader (--shift / --shift-axes), not in the file"
                )
        level = check_level(shift_level)
        if level > 0.0:
            # the file's own (level-0) values must be valid too, even where a shift target
            # overrides them at this level: a bad base is a bad file at every level
            _validate(apply_shift(tree, 0.0, shift_axes), found)
        shifted = apply_shift(tree, level, shift_axes)
        shifted["shift_level"] = level
        shifted["shift_axes"] = list(moved_axes(tree, level, shift_axes))
        shifted["source"] = str(found.resolve())
        _resolve_sumocfg(shifted, found.resolve().parent)
        scenario = _validate(shifted, found)
        network = scenario.network
        if network.type is NetworkType.FILE and not Path(network.sumocfg).is_file():
            raise ScenarioError(f"network.sumocfg: no such file: {network.sumocfg}")
    except ScenarioError as exc:
        message = str(exc)
        prefix = f"{where}: "
        raise ScenarioError(message if message.startswith(prefix) else prefix + message) from None
    return scenario


DEFAULT_HASH_EXCLUDE = frozenset({"name", "description", "source"})


def scenario_hash(scenario: Scenario, sections: Sequence[str] | None = None) -> str:
    """A stable SHA-256 (hex) of chosen top-level sections of a scenario.

    ``sections=None`` hashes everything that changes the simulation (all fields but ``name``,
    ``description`` and ``source``). The SUMO backend keys its network cache on
    ``scenario_hash(s, ["network"])``. For a ``file`` network only the path is hashed, not
    the files it points to.
    """
    fields = list(Scenario.model_fields)
    if sections is None:
        chosen = [f for f in fields if f not in DEFAULT_HASH_EXCLUDE]
    else:
        unknown = [s for s in sections if s not in fields]
        if unknown:
            raise ScenarioError(
                f"scenario_hash: unknown section '{unknown[0]}' "
                f"(expected one of: {', '.join(fields)})"
            )
        chosen = list(dict.fromkeys(sections))
    payload = scenario.model_dump(mode="json", include=set(chosen))
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


__all__ = [
    "PRESETS_DIR",
    "SHIFT_AXES",
    "load_scenario",
    "parse_axes",
    "preset_names",
    "preset_path",
    "scenario_hash",
]
