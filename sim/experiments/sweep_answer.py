"""The sweep report's answer: does a gate beat chance, per level (``report.md``, ``stats.csv``).

Per level and policy, from the cells (every policy ran the same seeds; only seeds where both
cells of a comparison finished are paired), with :mod:`sim.experiments.paired_stats`:

- collision and TTC-breach rates with exact (Clopper-Pearson) 95 % intervals;
- exact McNemar tests against ``ungated`` and, for a gate policy (``gated:``, ``task:``),
  against its random twin at the matched fallback rate (``random:auto`` for the first gate
  policy of the sweep, ``random:auto=POLICY`` for the named one);
- the closed-loop improvement score ``IS_cl`` of a gate policy on both rates, between its
  random twin (0) and ``oracle`` (1), with a paired bootstrap interval over seeds
  (``undefined`` when the interval of ``CR_random - CR_oracle`` contains 0);
- detection lead time (``detection_lead_s``: from the first alarm, within the metric's
  window, to the first collision, else the minimum TTC below 3 s, else the closest approach):
  the episodes that have one, their median and mean;
- and per level a power statement: with the level's paired seeds, the smallest collision rate
  whose halving the exact McNemar test detects at alpha 0.05 with power 0.8 (independent and
  nested pairings), the power to detect a halving of ``ungated``'s observed rate, and for
  each random twin the smallest drop from its TTC-breach rate that the seeds detect.

The answer in words, per level and gate policy and outcome (:func:`verdict`): *beats chance*
when the test against its random twin rejects at alpha 0.05 with the twin having more events,
*worse than chance* when it rejects the other way, else *not shown to differ from chance*.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from sim.errors import SimError
from sim.experiments.paired_stats import (
    bootstrap_is,
    clopper_pearson,
    mcnemar,
    mcnemar_power,
    min_detectable_drop,
    min_detectable_halving,
)

OUTCOMES = (("collision", "collisions"), ("ttc_breach", "TTC < 1.5 s"))
ALPHA = 0.05
POWER = 0.8


def _by_seed(records: list[dict], level: float, policy: str) -> dict[int, dict]:
    return {
        int(r["seed"]): r["metrics"]
        for r in records
        if r["level"] == level and r["policy"] == policy and r.get("status") == "ok"
    }


def _paired(a: dict[int, dict], b: dict[int, dict], key: str) -> tuple[np.ndarray, np.ndarray]:
    seeds = sorted(set(a) & set(b))
    return (
        np.array([bool(a[s].get(key)) for s in seeds], bool),
        np.array([bool(b[s].get(key)) for s in seeds], bool),
    )


def random_twins(policies: list[str]) -> dict[str, str]:
    """Gate policy -> the random policy matched to its rate (see the module docstring)."""
    from sim.experiments.random_twin import auto_target

    out = {}
    for p in policies:
        try:
            target = auto_target(p, policies)
        except SimError:  # a report of a sweep run without its gate policy: no twin
            target = None
        if target is not None:
            out.setdefault(target, p)
    return out


def answer_rows(records: list[dict], levels: list[float], policies: list[str]) -> list[dict]:
    """One row per (level, policy) with every statistic of the module docstring."""
    twins = random_twins(policies)
    rows = []
    for lv in levels:
        cells = {p: _by_seed(records, lv, p) for p in policies}
        for pol in policies:
            mine = cells[pol]
            row: dict = {"level": lv, "policy": pol, "n": len(mine)}
            for key, _ in OUTCOMES:
                row[key] = clopper_pearson(sum(bool(m.get(key)) for m in mine.values()), len(mine))
                if "ungated" in cells and pol != "ungated":
                    row[f"{key}_vs_ungated"] = mcnemar(*_paired(cells["ungated"], mine, key))
                twin = twins.get(pol)
                if twin is not None:
                    row["twin"] = twin
                    row[f"{key}_vs_random"] = mcnemar(*_paired(cells[twin], mine, key))
                    if "oracle" in cells:
                        seeds = sorted(set(cells[twin]) & set(mine) & set(cells["oracle"]))
                        arms = [
                            np.array([bool(c[s].get(key)) for s in seeds], bool)
                            for c in (cells[twin], mine, cells["oracle"])
                        ]
                        row[f"{key}_is_cl"] = bootstrap_is(*arms)
            leads = [
                float(m["detection_lead_s"])
                for m in mine.values()
                if isinstance(m.get("detection_lead_s"), int | float)
                and math.isfinite(m["detection_lead_s"])
            ]
            row["lead"] = (
                len(leads),
                float(np.median(leads)) if leads else math.nan,
                float(np.mean(leads)) if leads else math.nan,
            )
            rows.append(row)
    return rows


def verdict(test) -> str:
    """The words for a test of a gate against its random twin (module docstring)."""
    if test is None or test.pairs == 0:
        return "not compared"
    if test.p_value <= ALPHA and test.b != test.c:
        return "beats chance" if test.b > test.c else "worse than chance"
    return "not shown to differ from chance"


def answer_lines(rows: list[dict]) -> list[str]:
    """One line per (level, gate policy): its verdict on both outcomes."""
    lines = []
    for r in rows:
        if "twin" not in r:
            continue
        parts = []
        for key, lab in OUTCOMES:
            t = r.get(f"{key}_vs_random")
            parts.append(f"{lab}: {verdict(t)} ({_test(t)})")
        lines.append(f"- level {r['level']:g}, {r['policy']} vs {r['twin']}: " + "; ".join(parts))
    return lines


def power_lines(records: list[dict], levels: list[float], policies: list[str]) -> list[str]:
    """The power statement, one line per level."""
    lines = []
    for lv in levels:
        sizes = [len(_by_seed(records, lv, p)) for p in policies]
        n = min(sizes) if sizes else 0
        if n == 0:
            continue
        ind = min_detectable_halving(n, ALPHA, POWER, "independent")
        nest = min_detectable_halving(n, ALPHA, POWER, "nested")
        text = (
            f"- level {lv:g}: {n} paired seeds. A halving of the collision rate from p to p/2 is "
            f"detected (exact McNemar, alpha {ALPHA:g}, power {POWER:g}) only from p = "
            f"{_rate(ind)} with independent arms, p = {_rate(nest)} when the policy's "
            "collisions are a subset of the reference's."
        )
        ung = _by_seed(records, lv, "ungated")
        if ung:
            p = sum(bool(m.get("collision")) for m in ung.values()) / len(ung)
            pw = mcnemar_power(n, p, p / 2, ALPHA, "independent")
            text += f" At ungated's {p:.1%} the power to detect its halving is {pw:.2f}."
        text += _breach_power(records, lv, policies)
        lines.append(text)
    return lines


def _breach_power(records: list[dict], level: float, policies: list[str]) -> str:
    """The TTC-breach half of a level's power line: per gate policy and its random twin, the
    smallest drop from the twin's observed breach rate that their paired seeds detect
    (independent arms, the pessimistic pairing); empty without a twin."""
    parts = []
    for gate, twin in random_twins(policies).items():
        cells, gated = _by_seed(records, level, twin), _by_seed(records, level, gate)
        n = len(set(cells) & set(gated))
        if n == 0:
            continue
        p = sum(bool(m.get("ttc_breach")) for m in cells.values()) / len(cells)
        d = min_detectable_drop(n, p, ALPHA, POWER, "independent")
        drop = "no drop" if not math.isfinite(d) else f"a drop of {100 * d:.0f} points or more"
        parts.append(
            f" TTC < 1.5 s, {gate} vs {twin} ({n} paired seeds): from the twin's {p:.1%}, "
            f"{drop} is detected with power {POWER:g} (independent arms)."
        )
    return "".join(parts)


def _rate(p: float) -> str:
    return "no rate up to 100%" if not math.isfinite(p) else f"{p:.1%}"


def _ci(ci: tuple[float, float, float], n: int) -> str:
    m, lo, hi = ci
    if not math.isfinite(m):
        return "n/a"
    return f"{round(m * n)}/{n} [{100 * lo:.0f}, {100 * hi:.0f}]%"


def _test(t) -> str:
    if t is None or t.pairs == 0:
        return "n/a"
    return f"{t.b}/{t.c} p={t.p_value:.3g}"


def _is(s) -> str:
    if s is None:
        return "n/a"
    if not s.defined:
        return f"undefined (R-O {s.denominator:+.2f} [{s.den_low:+.2f}, {s.den_high:+.2f}])"
    return f"{s.value:.2f} [{s.low:.2f}, {s.high:.2f}]"


def answer_markdown(records: list[dict], levels: list[float], policies: list[str]) -> list[str]:
    """The report's answer sections (Markdown lines)."""
    rows = answer_rows(records, levels, policies)
    head = ["level", "policy", "n"]
    for _, lab in OUTCOMES:
        head += [f"{lab} [CP 95%]", f"{lab} vs ungated b/c", f"{lab} vs random twin b/c"]
    lines = [
        "## Does the gate beat chance?",
        "",
        "Exact Clopper-Pearson intervals; exact McNemar tests on the seeds both cells of a "
        "comparison finished: b/c = episodes with the event under the reference only / "
        "under the policy only, two-sided p. A gate policy's random twin falls back at "
        "random at its own fallback rate (random:auto, random:auto=POLICY; random:spell "
        "matches its mean spell too).",
        "",
        *answer_lines(rows),
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in rows:
        cells = [f"{r['level']:g}", r["policy"], str(r["n"])]
        for key, _ in OUTCOMES:
            cells += [
                _ci(r[key], r["n"]),
                _test(r.get(f"{key}_vs_ungated")),
                _test(r.get(f"{key}_vs_random")),
            ]
        lines.append("| " + " | ".join(cells) + " |")
    gates = [r for r in rows if "twin" in r]
    if gates:
        lines += [
            "",
            "Closed-loop improvement score IS_cl = (CR_random - CR_policy) / (CR_random - "
            "CR_oracle) against the random twin and `oracle`, 95 % paired bootstrap interval "
            "over seeds; undefined when the interval of CR_random - CR_oracle (R-O) contains "
            "0. Detection lead: episodes with an alarm within the lead window, median and "
            "mean seconds from the first alarm to the critical moment.",
            "",
            "| level | policy | random twin | IS_cl collisions | IS_cl TTC breach | lead n | "
            "lead median [s] | lead mean [s] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in gates:
            n_lead, med, mean = r["lead"]
            lines.append(
                f"| {r['level']:g} | {r['policy']} | {r['twin']} | "
                f"{_is(r.get('collision_is_cl'))} | {_is(r.get('ttc_breach_is_cl'))} | "
                f"{n_lead} | {_num(med)} | {_num(mean)} |"
            )
    power = power_lines(records, levels, policies)
    if power:
        lines += ["", "## Power", "", *power]
    return lines


def _num(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.2f}"


def write_stats_csv(out: Path, records: list[dict], levels, policies) -> Path:
    """``stats.csv``: one row per (level, policy) with the answer's numbers."""
    rows = answer_rows(records, list(levels), list(policies))
    path = Path(out) / "stats.csv"
    head = ["level", "policy", "n", "random_twin"]
    for key, _ in OUTCOMES:
        head += [f"{key}_{x}" for x in ("events", "rate", "cp_low", "cp_high")]
        for ref in ("ungated", "random"):
            head += [f"{key}_vs_{ref}_{x}" for x in ("pairs", "b", "c", "p")]
        head += [f"{key}_is_cl{x}" for x in ("", "_low", "_high", "_defined")]
        head += [f"{key}_is_cl_den{x}" for x in ("", "_low", "_high")]
    head += ["lead_n", "lead_median_s", "lead_mean_s"]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        for r in rows:
            vals: list = [r["level"], r["policy"], r["n"], r.get("twin", "")]
            for key, _ in OUTCOMES:
                m, lo, hi = r[key]
                vals += [round(m * r["n"]) if math.isfinite(m) else "", m, lo, hi]
                for ref in ("ungated", "random"):
                    t = r.get(f"{key}_vs_{ref}")
                    vals += ["", "", "", ""] if t is None else [t.pairs, t.b, t.c, t.p_value]
                s = r.get(f"{key}_is_cl")
                vals += (
                    [""] * 7
                    if s is None
                    else [s.value, s.low, s.high, s.defined, s.denominator, s.den_low, s.den_high]
                )
            vals += list(r["lead"])
            w.writerow(vals)
    return path
