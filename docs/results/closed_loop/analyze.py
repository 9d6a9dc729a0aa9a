"""The tables of this folder's README from its ``cells.csv`` (run from the repository root).

    .venv/bin/python docs/results/closed_loop/analyze.py docs/results/closed_loop/cells.csv

Prints, as Markdown: the outcome table per level and policy, exact two-sided sign tests on
the seeds where two policies differ (the cells of one seed see the same traffic until the
egos act differently: every cell runs in a fresh process, see
``sim/experiments/episode_pool.py``), the online failure detection of ``ungated`` per level,
and the gate's detection lead.
"""

from __future__ import annotations

import csv
import math
import sys
from statistics import mean

from scipy.stats import binomtest

POLICIES = ("ungated", "gated:TE", "random:auto", "fallback", "oracle")
PAIRS = (("ungated", "gated:TE"), ("random:auto", "gated:TE"), ("ungated", "fallback"))
ONLINE = ("online_error_rate", "online_ade_m", "online_auroc_TE", "online_auroc_DE",
          "online_auroc_MI", "online_auroc_FPE_avg")  # fmt: skip


def flag(row: dict, name: str) -> bool:
    return row[name] == "True"


def number(row: dict, name: str) -> float:
    try:
        return float(row[name])
    except ValueError:  # empty: not defined for this cell
        return math.nan


def sign_test(a: int, b: int) -> float:
    """Two-sided exact sign test p-value of ``a`` vs ``b`` discordant pairs (a binomial test
    of ``a`` successes in ``a + b`` at p = 0.5); 1.0 without discordant pairs."""
    if a + b == 0:
        return 1.0
    return float(binomtest(a, a + b, 0.5).pvalue)


def main(path: str) -> None:
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["status"] == "ok"]
    cells = {(float(r["level"]), int(r["seed"]), r["policy"]): r for r in rows}
    levels = sorted({k[0] for k in cells})
    seeds = sorted({k[1] for k in cells})
    print("| level | policy | collisions | TTC < 1.5 s | crossed in 120 s | fallback share |")
    print("|---|---|---|---|---|---|")
    for level in levels:
        for policy in POLICIES:
            rs = [cells[(level, s, policy)] for s in seeds if (level, s, policy) in cells]
            n = len(rs)
            counts = [sum(flag(r, m) for r in rs) for m in ("collision", "ttc_breach", "crossed")]
            share = mean(number(r, "gate_fallback_fraction") for r in rs) if rs else math.nan
            print(f"| {level:g} | {policy} | " + " | ".join(f"{c}/{n}" for c in counts)
                  + f" | {share:.2f} |")  # fmt: skip
    hits = [r for r in rows if flag(r, "collision")]
    standing = sum(flag(r, "collision_ego_stationary") for r in hits)
    print(f"\ncollisions with the ego standing or nearly so: {standing} of {len(hits)}\n")
    print("| level | metric | pair | only the first | only the second | sign test p |")
    print("|---|---|---|---|---|---|")
    for first, second in PAIRS:
        for level in levels:
            for metric in ("collision", "ttc_breach"):
                a = b = 0
                for s in seeds:
                    ra, rb = cells.get((level, s, first)), cells.get((level, s, second))
                    if ra is None or rb is None:
                        continue
                    a += flag(ra, metric) and not flag(rb, metric)
                    b += flag(rb, metric) and not flag(ra, metric)
                print(f"| {level:g} | {metric} | {first} vs {second} | {a} | {b} | "
                      f"{sign_test(a, b):.3f} |")  # fmt: skip
    print("\nonline detection, ungated, mean over episodes:\n")
    print("| level | " + " | ".join(ONLINE) + " |")
    print("|---|" + "---|" * len(ONLINE))
    for level in levels:
        rs = [cells[(level, s, "ungated")] for s in seeds if (level, s, "ungated") in cells]
        vals = [mean(v for v in (number(r, m) for r in rs) if not math.isnan(v)) for m in ONLINE]
        print(f"| {level:g} | " + " | ".join(f"{v:.3f}" for v in vals) + " |")
    print("\ngate:TE detection lead (first alarm before the critical moment):\n")
    for level in levels:
        rs = [cells[(level, s, "gated:TE")] for s in seeds if (level, s, "gated:TE") in cells]
        leads = [v for v in (number(r, "detection_lead_s") for r in rs) if not math.isnan(v)]
        lead = f"{mean(leads):.1f} s" if leads else "none"
        print(f"- level {level:g}: {lead} over {len(leads)} episodes with an alarm in the window")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/results/closed_loop/cells.csv")
