"""Generated bad command lines for every predguard command (issue 14, items 1 and 9).

:func:`bad_command_lines` walks the Typer app's click commands and, for each, builds argument
lists that each break exactly one rule: no arguments, an unknown option, an extra argument,
an option without its value, and for every numeric option a non-number, a fraction for an
integer, NaN and infinities for a float, and values just outside its declared range. The
other required arguments get harmless placeholders, so a command line is refused before a
command does any work. Shared by ``tests/sim/cli/test_usage_errors.py`` and
``bench/bench_bad_inputs.py``.
"""

from __future__ import annotations

import types
import typing
from dataclasses import dataclass
from pathlib import Path

import typer.main

from sim.cli.app import app

SCENARIO_PARAMS = frozenset({"file", "scenario"})


@dataclass(frozen=True)
class BadLine:
    """One command line and the option or argument it gets wrong (None: the command itself)."""

    args: tuple[str, ...]
    culprit: str | None
    why: str


def numeric_kind(param) -> tuple[str, float | None, float | None]:
    """``(kind, min, max)`` of a parameter: kind ``int``, ``float`` or ``other``.

    Typer >= 0.20 keeps the annotation in ``param.type_descriptor`` and the range on the
    parameter; older Typer hands click a ``click.IntRange``/``FloatRange`` in ``param.type``.
    """
    desc = getattr(param, "type_descriptor", None)
    if desc is not None:
        ann = desc.annotation
        options = [a for a in typing.get_args(ann) if a is not type(None)]
        if typing.get_origin(ann) in (typing.Union, types.UnionType) and len(options) == 1:
            ann = options[0]
        kind = "int" if ann is int else "float" if ann is float else "other"
        return kind, getattr(param, "min", None), getattr(param, "max", None)
    click_type = getattr(param, "type", None)
    name = type(click_type).__name__
    kind = "int" if name.startswith("Int") else "float" if name.startswith("Float") else "other"
    return kind, getattr(click_type, "min", None), getattr(click_type, "max", None)


def commands() -> dict[str, object]:
    """``"scenario show" -> click command`` for every leaf command of the app."""
    root = typer.main.get_command(app)
    out: dict[str, object] = {}
    stack = [((), root)]
    while stack:
        path, cmd = stack.pop()
        subs = getattr(cmd, "commands", None)
        if subs:
            for name, sub in subs.items():
                stack.append(((*path, name), sub))
        else:
            out[" ".join(path)] = cmd
    return dict(sorted(out.items()))


def _placeholder(param, tmp: Path) -> str:
    if param.name in SCENARIO_PARAMS:
        return "sumo_cross"
    return str(tmp / f"missing_{param.name}")


def _base_args(cmd, tmp: Path) -> list[str]:
    """Placeholders for every required argument and option of ``cmd``."""
    args: list[str] = []
    for param in cmd.params:
        if not param.required:
            continue
        if param.param_type_name == "argument":
            args.append(_placeholder(param, tmp))
        else:
            args += [param.opts[0], _placeholder(param, tmp)]
    return args


def _bad_values(param) -> list[tuple[str, str]]:
    """``(value, why)`` pairs every one of which ``param`` must refuse."""
    kind, low, high = numeric_kind(param)
    values: list[tuple[str, str]] = []
    if kind == "int":
        values += [("abc", "not a number"), ("1.5", "a fraction"), ("", "empty")]
        if low is not None:
            values.append((str(int(low) - 1), "below its minimum"))
        if high is not None:
            values.append((str(int(high) + 1), "above its maximum"))
        values.append(("99999999999999999999999", "huge"))
    elif kind == "float":
        values += [("abc", "not a number"), ("nan", "NaN"), ("inf", "infinite")]
        values += [("-inf", "minus infinite"), ("", "empty")]
        if low is not None:
            values.append((repr(float(low) - 1.0), "below its minimum"))
        if high is not None:
            values.append((repr(float(high) + 1.0), "above its maximum"))
    return values


def bad_command_lines(tmp: Path) -> list[BadLine]:
    """Every generated bad command line of every command (see the module docstring)."""
    lines = [BadLine((), None, "no command"), BadLine(("no-such-command",), None, "unknown")]
    for name, cmd in commands().items():
        words = tuple(name.split())
        base = _base_args(cmd, tmp)
        if any(p.required for p in cmd.params):
            lines.append(BadLine(words, None, "no arguments"))
        lines.append(BadLine((*words, *base, "--no-such-option"), None, "unknown option"))
        takes_many = any(p.param_type_name == "argument" and p.nargs != 1 for p in cmd.params)
        if not takes_many:
            lines.append(BadLine((*words, *base, "extra"), None, "extra argument"))
        for param in cmd.params:
            if param.param_type_name != "option" or getattr(param, "is_flag", False):
                continue
            flag = param.opts[0]
            lines.append(BadLine((*words, *base, flag), flag, "option without its value"))
            for value, why in _bad_values(param):
                lines.append(BadLine((*words, *base, flag, value), flag, why))
    return lines
