"""Post hoc, after the preregistered test: what the study's TTC < 1 s episodes looked like.

    .venv/bin/python docs/results/closed_loop/study_session11/replay_context.py STUDY_SWEEP OUT

The study's cells predate the worst-TTC-moment metrics (:mod:`sim.metrics.ttc_context`), so
this script runs again every cell of the study whose episode fell below 1 s TTC under either
policy (both policies of each such seed, the twin at its resolved rate), with the same
scenario, level, seed and early end, into ``OUT`` (a sweep folder). It checks that every
replayed cell reproduces the study's own metrics exactly (the loop is deterministic per
seed; a mismatch is printed and counted), then writes ``replay_context.md`` beside this
script: per policy, the breaches by geometry (rear / front / crossing), by the gate's state
at the worst moment, and the ego's speed then. This analysis was not preregistered.
"""

from __future__ import annotations

import math
import sys
from collections import Counter
from pathlib import Path

import numpy as np
from analyze import study9  # this folder's analysis (the script's folder is on sys.path)

from sim.experiments.spec import RunSpec
from sim.experiments.sweep import run_sweep
from sim.experiments.sweep_cells import read_cells

HERE = Path(__file__).resolve().parent
SHARED = ("collision", "min_ttc_s", "hard_brakes", "crossed", "gate_fallback_fraction")


def _num(v: float | None) -> float:
    """A metric as a float: the cells' JSON stores NaN as null."""
    return math.nan if v is None else float(v)


def main(study: Path, out: Path) -> None:
    cells = [r for r in read_cells(study).values() if r.get("status") == "ok"]
    twin = next(r["resolved_policy"] for r in cells if r["policy"] == "random:spell")
    seeds = sorted({int(r["seed"]) for r in cells if study9.deep_breach(r["metrics"])})
    print(f"{len(seeds)} seeds with a TTC < 1 s episode; replaying gated:TE and {twin}")
    spec = RunSpec("sumo_cross", end_after_cleared_s=5.0)
    run_sweep(spec, [1.0], seeds, ["gated:TE", twin], out, workers=2, report=False)
    study_by = {(int(r["seed"]), r["resolved_policy"]): r["metrics"] for r in cells}
    replay = [r for r in read_cells(out).values() if r.get("status") == "ok"]
    mismatched = []
    for r in replay:
        old = study_by.get((int(r["seed"]), r["resolved_policy"]))
        if old is None or any(old[k] != r["metrics"][k] for k in SHARED):
            mismatched.append((r["seed"], r["resolved_policy"]))
    lines = [
        "# The TTC < 1 s episodes of the study, replayed (post hoc, not preregistered)",
        "",
        f"`replay_context.py` at the commit that added it: {len(seeds)} seeds of the study had "
        f"a TTC < 1 s episode under either policy; both policies' cells of each were run "
        f"again ({len(replay)} cells). Replays that differ from the study's own metrics "
        f"({', '.join(SHARED)}): {len(mismatched)} {mismatched if mismatched else ''}.",
        "",
        "| policy | TTC < 1 s episodes | rear | front | crossing | worst moment in fallback "
        "| ego speed then, median [m/s] | seconds since the last plan switch, median |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for policy in ("gated:TE", twin):
        ms = [
            r["metrics"]
            for r in replay
            if r["resolved_policy"] == policy and study9.deep_breach(r["metrics"])
        ]
        geo = Counter(m["min_ttc_geometry"] for m in ms)
        since = [v for m in ms if math.isfinite(v := _num(m["min_ttc_since_switch_s"]))]
        lines.append(
            f"| {policy} | {len(ms)} | {geo['rear']} | {geo['front']} | {geo['crossing']} | "
            f"{sum(bool(m['min_ttc_in_fallback']) for m in ms)} | "
            f"{np.median([m['min_ttc_ego_speed_mps'] for m in ms]) if ms else math.nan:.2f} | "
            f"{np.median(since) if since else math.nan:.1f} |"
        )
    lines += ["", "Per episode (seed, policy: min TTC, foe, geometry, gate, since switch):", ""]
    for r in sorted(replay, key=lambda r: (r["seed"], r["resolved_policy"])):
        m = r["metrics"]
        if study9.deep_breach(m):
            lines.append(
                f"- {r['seed']} {r['resolved_policy']}: {m['min_ttc_s']:.2f} s, "
                f"{m['min_ttc_with']}, {m['min_ttc_geometry']}, "
                f"{'fallback' if m['min_ttc_in_fallback'] else 'nominal'}, "
                f"{_num(m['min_ttc_since_switch_s']):.1f} s"
            )
    (HERE / "replay_context.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
