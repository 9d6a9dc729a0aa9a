"""Generated bad scenario files (issue 14, items 4 and 9): a preset with one rule broken.

Each :class:`Mutation` takes a shipped preset's parsed tree and breaks exactly one
documented rule of ``scenarios/spec.py``: a number past its bound, ``inf``/``-inf``/``nan``,
a fraction for an integer, a wrong type, an unknown key or enum value, a table for a value,
a missing ``backend``, nesting past the loader's limit, or the same in a ``[shift]`` target.
Plus whole-file faults: empty, garbage bytes, truncated text. Every one must be refused with
one line. Shared by ``tests/scenarios/test_mutations.py`` and ``bench/bench_bad_inputs.py``.
"""

from __future__ import annotations

import math
import random
import tomllib
from dataclasses import dataclass
from typing import Any

from scenarios.loader import preset_names, preset_path
from scenarios.schema import leaf_kind, node_at
from scenarios.spec import Scenario

SECTIONS = ("network", "demand", "behavior", "sensing", "ego", "episode")


@dataclass(frozen=True)
class Mutation:
    """One bad scenario file: its text and what it breaks."""

    text: str
    why: str


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\\\", "\\\\\\\\").replace('"', '\\\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f'"{k}" = {_fmt(v)}' for k, v in value.items()) + "}"
    raise TypeError(type(value))


def to_toml(tree: dict[str, Any]) -> str:
    """A TOML document of ``tree`` (scalars first, then one inline table per sub-table)."""
    lines = [f'"{k}" = {_fmt(v)}' for k, v in tree.items() if not isinstance(v, dict)]
    for key, value in tree.items():
        if isinstance(value, dict):
            lines.append(f'"{key}" = {_fmt(value)}')
    return "\n".join(lines) + "\n"


def _leaves(tree: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out = []
    for key, value in tree.items():
        path = (*prefix, key)
        if isinstance(value, dict):
            out.extend(_leaves(value, path))
        else:
            out.append(path)
    return out


def _set(tree: dict[str, Any], path: tuple[str, ...], value: Any) -> None:
    for key in path[:-1]:
        tree = tree.setdefault(key, {})
    tree[path[-1]] = value


def _bounds(path: tuple[str, ...]) -> tuple[float | None, float | None]:
    node = node_at(Scenario, path)
    low = high = None
    for m in node.metadata if node else ():
        low = getattr(m, "ge", None) if getattr(m, "ge", None) is not None else low
        low = getattr(m, "gt", None) if getattr(m, "gt", None) is not None else low
        high = getattr(m, "le", None) if getattr(m, "le", None) is not None else high
        high = getattr(m, "lt", None) if getattr(m, "lt", None) is not None else high
    return low, high


def _bad_values(path: tuple[str, ...], rng: random.Random) -> list[tuple[Any, str]]:
    """Values the spec must refuse at ``path`` (a leaf of a section)."""
    node = node_at(Scenario, path)
    if node is None or node.kind != "leaf":
        return [(1.0, "a value for a table")]
    kind = leaf_kind(node)
    bad: list[tuple[Any, str]] = [({"x": 1}, "a table"), ([1, 2], "a list")]
    if kind in ("int", "float"):
        low, high = _bounds(path)
        bad += [(math.inf, "inf"), (-math.inf, "-inf"), ("1.0", "a string")]
        bad += [(True, "a boolean")]
        if kind == "float":
            bad.append((math.nan, "nan"))
            bad.append((1e300, "1e300"))
        else:
            bad.append((1.5, "a fraction for an integer"))
            bad.append((10**30, "a huge integer"))
        if low is not None:
            bad.append(((low - 1 - rng.random()) if kind == "float" else int(low) - 1, "below"))
        if high is not None:
            step = 1 + rng.random() * high if kind == "float" else 1
            bad.append(((high + step) if kind == "float" else int(high) + 1, "above"))
    elif node.annotation is bool:
        bad += [(1, "an integer for a boolean"), ("yes", "a string for a boolean")]
    else:
        bad += [("no-such-value", "an unknown choice"), (3, "a number for a choice")]
    return bad


def preset_trees() -> dict[str, dict[str, Any]]:
    return {name: tomllib.loads(preset_path(name).read_text()) for name in preset_names()}


def mutations(count: int, seed: int = 0) -> list[Mutation]:
    """``count`` bad scenario files drawn from every preset (deterministic in ``seed``)."""
    rng = random.Random(seed)
    trees = preset_trees()
    names = sorted(trees)
    out: list[Mutation] = [
        Mutation("", "empty file"),
        Mutation("# just a comment\n", "comments only"),
        Mutation("\x00\xff garbage \x13", "garbage bytes"),
        Mutation("[behavior]\nsigma = 0.2\n", "no backend"),
        Mutation('backend = "sumo"\nx = ' + "[" * 200 + "]" * 200 + "\n", "deep nesting"),
        Mutation(
            'backend = "sumo"\n'
            + "[a." * 1
            + "b]\n"
            + "c = {d = {e = {f = {g = {h = {i = {j = 1}}}}}}}\n",
            "deep tables",
        ),
    ]
    while len(out) < count:
        name = rng.choice(names)
        tree = {k: (dict(v) if isinstance(v, dict) else v) for k, v in trees[name].items()}
        tree = tomllib.loads(to_toml(trees[name]))  # a deep copy
        choice = rng.random()
        text_fault = None
        if choice < 0.6:
            leaves = [p for p in _leaves(tree) if p[0] in SECTIONS]
            path = rng.choice(leaves)
            value, why = rng.choice(_bad_values(path, rng))
            _set(tree, path, value)
            why = f"{name}: {'.'.join(path)} = {why}"
        elif choice < 0.8:
            targets = [p for p in _leaves(tree.get("shift", {})) if len(p) > 2]
            if not targets:
                continue
            path = rng.choice(targets)
            value, why = rng.choice(_bad_values(path[1:], rng))
            _set(tree["shift"], path, value)
            why = f"{name}: shift.{'.'.join(path)} = {why}"
        elif choice < 0.9:
            section = rng.choice([*SECTIONS, "shift"])
            _set(tree, (section, f"no_such_key_{rng.randrange(100)}"), 1.0)
            why = f"{name}: unknown key in {section}"
        elif choice < 0.95:
            tree.pop("backend", None)
            why = f"{name}: backend removed"
        else:
            text = to_toml(tree)
            text_fault = text[: rng.randrange(1, max(2, len(text) // 3))] + '"unterminated'
            why = f"{name}: truncated text"
        out.append(Mutation(text_fault if text_fault is not None else to_toml(tree), why))
    return out[:count]
