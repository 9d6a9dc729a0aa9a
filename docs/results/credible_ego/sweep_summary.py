"""The issue-16 targets from sweep folders: per (level, policy) collisions, TTC below 1.5 s
and crossings within 120 s, with exact 95 % (Clopper-Pearson) intervals.

``python docs/results/credible_ego/sweep_summary.py DIR...`` (each DIR a ``predguard sweep``
--out folder; its ``cells/*.json``)."""

from __future__ import annotations

import collections
import json
import sys
from pathlib import Path

from scipy.stats import binomtest

TTC_BREACH_S = 1.5


def rate(k: int, n: int) -> str:
    lo, hi = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    return f"{k}/{n} ({100 * k / n:.0f} %, {100 * lo:.0f}-{100 * hi:.0f} %)"


def main(folders: list[str]) -> None:
    rows: dict[tuple[str, str, float, str], list[dict]] = collections.defaultdict(list)
    for folder in folders:
        for path in sorted(Path(folder, "cells").glob("*.json")):
            cell = json.loads(path.read_text())
            if "metrics" not in cell:  # a failed cell (e.g. the ego never got in): say so
                print(f"{path.name}: {cell.get('status')}: {cell.get('error')}")
                continue
            commit = cell["provenance"]["git_commit"][:7]
            key = (Path(folder).name, commit, float(cell["level"]), cell["policy"])
            rows[key].append(cell["metrics"])
    print(
        "| sweep | code | level | policy | episodes | collisions | TTC < 1.5 s | crossed in 120 s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for (name, commit, level, policy), ms in sorted(rows.items()):
        n = len(ms)
        coll = sum(bool(m["collision"]) for m in ms)
        breach = sum(m["min_ttc_s"] < TTC_BREACH_S for m in ms)
        crossed = sum(bool(m["crossed"]) for m in ms)
        cells = f"{rate(coll, n)} | {rate(breach, n)} | {rate(crossed, n)}"
        print(f"| {name} | {commit} | {level:g} | {policy} | {n} | {cells} |")


if __name__ == "__main__":
    main(sys.argv[1:])
