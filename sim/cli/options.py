"""Option checks shared by the CLI's commands: refused values become click usage errors, so
the CLI prints one line and exits with code 2 (:func:`sim.cli.app.main`).

Click's numeric ranges let NaN through (every comparison with NaN is false) and accept
infinities, so float options that must be finite use :func:`finite` as their callback.
"""

from __future__ import annotations

import math

import typer

SEED_MAX = 2**31 - 1
"""Largest seed: SUMO's ``--seed`` is a C ``int``; episode ``i`` of a command uses ``seed + i``."""


def finite(value: float | None) -> float | None:
    """Typer callback: refuse NaN and +-inf (``None`` passes: the option was not given)."""
    if value is not None and not math.isfinite(value):
        raise typer.BadParameter(f"expected a finite number, got {value}")
    return value


def check_seed_range(seed: int, count: int, option: str = "--seed") -> None:
    """Refuse seeds ``seed .. seed + count - 1`` that leave ``[0, SEED_MAX]`` (usage error)."""
    if seed < 0 or seed + max(count, 1) - 1 > SEED_MAX:
        raise typer.BadParameter(
            f"seeds {seed}..{seed + max(count, 1) - 1} must lie in 0..{SEED_MAX}",
            param_hint=f"'{option}'",
        )
