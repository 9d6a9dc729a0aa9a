"""The study of session 9 from its sweep folder: the sweep's own report, plus the paired
comparisons the README cites (run from the repository root).

    .venv/bin/python docs/results/closed_loop/study_session9/analyze.py SWEEP_FOLDER [MORE ...]

Writes into this script's folder: ``cells.csv``, ``report.md``, ``stats.csv`` and the plots of
the sweep report (:func:`sim.experiments.sweep_report.write_report`, with every policy the
folders hold; a later folder adds policies, e.g. the spell-matched twin
``random:RATE:HOLD_S``, run on the same seeds), ``analysis.md`` and ``min_ttc_cdf.png``.

``analysis.md``, per comparison (``gated:TE`` against its random twin ``random:auto`` and
against ``ungated``), on the seeds both cells finished:

- collisions, TTC below 1.5 s, TTC below 1 s (:data:`DEEP_TTC_S`) and crossing within 120 s:
  counts, exact McNemar (b = events
  under the reference only, c = under the policy only, two-sided p);
- the episode's minimum TTC and its hard brakes: the median paired difference with a Wilcoxon
  signed-rank test (two-sided, zero differences dropped);
- the fallback shares: the gate's mean over its cells and the twin's realised mean (the
  twin's rate is the gate's mean, drawn per step, so the two should agree).
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.stats import wilcoxon  # noqa: E402

from sim.experiments.paired_stats import clopper_pearson, mcnemar  # noqa: E402
from sim.experiments.sweep_cells import read_cells  # noqa: E402
from sim.experiments.sweep_report import write_report  # noqa: E402

HERE = Path(__file__).resolve().parent
ORDER = ("ungated", "gated:TE", "random:auto", "oracle", "fallback")
COMPARISONS = (("random:auto", "gated:TE"), ("ungated", "gated:TE"), ("ungated", "random:auto"))
EVENTS = (
    ("collision", "collisions"),
    ("ttc_breach", "TTC < 1.5 s"),
    ("ttc_below_1s", "TTC < 1.0 s"),
    ("crossed", "crossed"),
)
DEEP_TTC_S = 1.0
"""A stricter breach than the metric's 1.5 s: the minimum TTCs pile up just below 1.5 s
(about 1.37 s, see ``min_ttc_cdf.png``), so the 1.5 s breach counts many routine
car-following approaches; below 1 s lies the tail."""
NUMBERS = (("min_ttc_s", "min TTC [s]"), ("hard_brakes", "hard brakes"))


def deep_breach(metrics: dict) -> bool:
    """A collision, or a minimum TTC below :data:`DEEP_TTC_S` (an undefined TTC is none)."""
    ttc = float(metrics.get("min_ttc_s", np.nan))
    return bool(metrics.get("collision")) or bool(np.isfinite(ttc) and ttc < DEEP_TTC_S)


def by_seed(records: list[dict], policy: str) -> dict[int, dict]:
    """Seed -> metrics of ``policy``'s finished cells, with ``ttc_below_1s`` added (minimum
    TTC below :data:`DEEP_TTC_S`; a collision counts, an undefined TTC does not)."""
    out = {}
    for r in records:
        if r["policy"] == policy and r.get("status") == "ok":
            m = dict(r["metrics"])
            m["ttc_below_1s"] = deep_breach(m)
            out[int(r["seed"])] = m
    return out


def compare(ref: dict[int, dict], pol: dict[int, dict]) -> list[str]:
    """Table rows of one paired comparison (see the module docstring)."""
    seeds = sorted(set(ref) & set(pol))
    rows = []
    for key, label in EVENTS:
        a = np.array([bool(ref[s].get(key)) for s in seeds])
        b = np.array([bool(pol[s].get(key)) for s in seeds])
        t = mcnemar(a, b)
        ra = clopper_pearson(int(a.sum()), len(seeds))
        rb = clopper_pearson(int(b.sum()), len(seeds))
        rows.append(
            f"| {label} | {len(seeds)} | {a.sum()} ({100 * ra[1]:.0f}-{100 * ra[2]:.0f}%) | "
            f"{b.sum()} ({100 * rb[1]:.0f}-{100 * rb[2]:.0f}%) | {t.b}/{t.c} | {t.p_value:.3g} |"
        )
    for key, label in NUMBERS:
        pairs = [
            (float(ref[s][key]), float(pol[s][key]))
            for s in seeds
            if np.isfinite(float(ref[s].get(key, np.nan)))
            and np.isfinite(float(pol[s].get(key, np.nan)))
        ]
        d = np.array([q - p for p, q in pairs])
        nz = d[d != 0]
        p = float(wilcoxon(nz).pvalue) if nz.size >= 10 else float("nan")
        rows.append(
            f"| {label}: median paired difference (policy - reference) | {len(pairs)} | "
            f"{np.median([p_ for p_, _ in pairs]):.2f} | {np.median([q for _, q in pairs]):.2f} | "
            f"{np.median(d):+.2f} | {p:.3g} (Wilcoxon, {nz.size} non-zero) |"
        )
    return rows


def section(cells: dict[str, dict[int, dict]], ref: str, pol: str) -> list[str]:
    """The Markdown section of one paired comparison: a heading and :func:`compare`'s table."""
    return [
        f"## {pol} vs {ref}",
        "",
        f"| outcome | pairs | {ref} | {pol} | b/c or median difference | p |",
        "|---|---|---|---|---|---|",
        *compare(cells[ref], cells[pol]),
        "",
    ]


def ttc_cdf(cells: dict[str, dict[int, dict]], path: Path) -> None:
    """Empirical CDF of the episodes' minimum TTC per policy (capped at 6 s)."""
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    for policy, rows in cells.items():
        v = np.sort([min(float(m["min_ttc_s"]), 6.0) for m in rows.values()])
        v = v[np.isfinite(v)]
        ax.step(v, np.arange(1, v.size + 1) / v.size, where="post", label=f"{policy} (n={v.size})")
    ax.axvline(1.5, color="0.5", lw=0.8, ls="--")
    ax.set_xlabel("episode's minimum TTC [s] (capped at 6)")
    ax.set_ylabel("share of episodes at or below")
    ax.set_title("sumo_cross, all axes at level 1")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(folders: list[Path]) -> None:
    records = [r for f in folders for r in read_cells(f).values()]
    present = {r["policy"] for r in records}
    policies = [p for p in ORDER if p in present] + sorted(present - set(ORDER))
    spell_twins = [p for p in policies if p.startswith("random:") and p != "random:auto"]
    comparisons = [
        *COMPARISONS[:1],
        *((t, "gated:TE") for t in spell_twins),
        *COMPARISONS[1:],
        *(("ungated", t) for t in spell_twins),
        *(("random:auto", t) for t in spell_twins),
    ]
    levels = sorted({float(r["level"]) for r in records})
    write_report(HERE, records, levels, policies)
    cells = {p: by_seed(records, p) for p in policies}
    lines = [
        "# Paired comparisons (generated by analyze.py)",
        "",
        f"{len(records)} cells from {', '.join(f'`{f.name}`' for f in folders)}; seeds "
        "finished per policy: " + ", ".join(f"{p} {len(c)}" for p, c in cells.items()) + ".",
        "",
    ]
    share = {
        p: np.mean([m["gate_fallback_fraction"] for m in cells[p].values()])
        for p in ("gated:TE", "random:auto", *spell_twins)
        if p in cells
    }
    switches = {
        p: np.mean([m["gate_switches"] for m in cells[p].values()])
        for p in ("gated:TE", "random:auto", *spell_twins)
        if p in cells
    }
    lines += [
        "Fallback share of the steps: " + ", ".join(f"{p} {v:.3f}" for p, v in share.items()),
        "",
        "Plan switches per episode, mean: "
        + ", ".join(f"{p} {v:.1f}" for p, v in switches.items()),
        "",
    ]
    for ref, pol in comparisons:
        if ref in cells and pol in cells:
            lines += section(cells, ref, pol)
    ttc_cdf(cells, HERE / "min_ttc_cdf.png")
    lines += ["![min TTC CDF](min_ttc_cdf.png)", ""]
    (HERE / "analysis.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main([Path(a) for a in sys.argv[1:]])
