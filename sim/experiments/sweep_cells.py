"""The cells of a sweep and their files: one JSON record per (level, seed, policy) cell.

A cell file ``OUT/cells/<key>.json`` is written at once when the cell finishes (atomic rename),
so an interrupted sweep keeps it and a resumed one skips it; :func:`read_cells` skips (and
reports) a file that does not read back as a JSON object.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

CELLS_DIR = "cells"


@dataclass(frozen=True)
class Cell:
    """One episode of the sweep."""

    level: float
    seed: int
    policy: str

    @property
    def key(self) -> str:
        """The cell's file name: exact in the level (``0.5`` as ``L0.5``; a level ``%g``
        would round, such as 0.1234561, by its full ``repr``), so no two cells share one."""
        safe = re.sub(r"[^A-Za-z0-9_.-]", "_", self.policy)
        return f"L{level_text(self.level)}_s{self.seed}_{safe}"


def level_text(level: float) -> str:
    """``level`` as short text that reads back as exactly the same float."""
    short = f"{level:g}"
    return short if float(short) == level else repr(float(level))


def jsonable(value):
    """NaN -> None, +-inf -> "inf"/"-inf", numpy scalars -> Python (for strict JSON)."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, str):
        value = value.item()
    if isinstance(value, float):
        if math.isnan(value):
            return None
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
    return value


def write_cell(out: Path, cell: Cell, record: dict) -> Path:
    path = out / CELLS_DIR / f"{cell.key}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(jsonable(record), indent=1, allow_nan=False))
    tmp.replace(path)
    return path


def read_cells(out: Path, unreadable: list[Path] | None = None) -> dict[str, dict]:
    """Cell key -> record of every cell file in ``out``; a file that is not a JSON object
    (a torn write, a disk fault) is skipped and appended to ``unreadable``."""
    folder = out / CELLS_DIR
    if not folder.is_dir():
        return {}
    cells: dict[str, dict] = {}
    for path in sorted(folder.glob("*.json")):
        try:
            record = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, ValueError, RecursionError):
            record = None
        if isinstance(record, dict):
            cells[path.stem] = record
        elif unreadable is not None:
            unreadable.append(path)
    return cells
