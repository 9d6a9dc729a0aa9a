"""The preregistered seven-arm study of session 12 from its sweep folder (run from the
repository root, once every cell has finished; ``PREREGISTRATION.md`` fixes the tests).

    .venv/bin/python docs/results/closed_loop/study_session12/analyze.py SWEEP [MORE ...]

- **Primary:** an episode whose minimum TTC falls below 1 s (a collision counts), ``gated:TE``
  against its spell-matched twin ``random:spell=gated:TE``, exact two-sided McNemar test on the
  seeds both finished (session 11's :func:`primary`, with its power figures).
- **Secondary:** the eight tests of the preregistration (:data:`SECONDARY`), Holm-corrected
  together (:func:`sim.experiments.paired_stats.holm`).
- **Pooled with session 11** (secondary, chosen after session 11's result was seen): the
  primary comparison as one exact conditional test on the discordant pairs summed over both
  studies (``POOL_WITH``, session 11's sweep folder).
- Every paired comparison in session 9's table format, the worst TTC moment's geometry per
  arm, the minimum-TTC CDF.

Writes into this script's folder: the sweep report of every policy (``report.md``,
``stats.csv``, the plots; :func:`sim.experiments.sweep_report.write_report`), ``cells.csv``,
``min_ttc_cdf.png`` and ``analysis.md``.
"""

from __future__ import annotations

import importlib.util
import sys
from collections import Counter
from pathlib import Path

import numpy as np
from scipy.stats import binomtest, wilcoxon

from sim.experiments.paired_stats import holm, mcnemar
from sim.experiments.sweep_cells import read_cells

HERE = Path(__file__).resolve().parent


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


study9 = _load("study9", HERE.parent / "study_session9/analyze.py")
study11 = _load("study11", HERE.parent / "study_session11/analyze.py")

UNGATED, GATE, TASK, TRAJ = "ungated", "gated:TE", "task:TE", "gated:FPE_z"
FALLBACK, ORACLE, TWIN = "fallback", "oracle", "random:spell=gated:TE"
ORDER = (UNGATED, GATE, TASK, TRAJ, TWIN, FALLBACK, ORACLE)
PRIMARY = "ttc_below_1s"
POOL_WITH = HERE.parent / "study_session11/sweep"
POOL_TWIN = "random:spell"
SECONDARY = (  # (outcome, reference, policy): the preregistration's family, in its order
    ("collision", TWIN, GATE),
    ("ttc_breach", TWIN, GATE),
    ("hard_brakes", TWIN, GATE),
    (PRIMARY, GATE, TASK),
    (PRIMARY, GATE, TRAJ),
    (PRIMARY, UNGATED, GATE),
    ("collision", UNGATED, GATE),
    ("crossed", UNGATED, GATE),
)
COUNTED = ("hard_brakes",)
"""Secondary outcomes that are counts per episode (Wilcoxon signed-rank), not events."""


def paired_test(cells: dict[str, dict[int, dict]], key: str, ref: str, pol: str) -> tuple:
    """``(pairs, summary, p)`` of one secondary test on the seeds both arms finished."""
    seeds = sorted(set(cells[ref]) & set(cells[pol]))
    if key in COUNTED:
        d = np.array([float(cells[pol][s][key]) - float(cells[ref][s][key]) for s in seeds])
        nz = d[d != 0]
        p = float(wilcoxon(nz).pvalue) if nz.size >= 10 else float("nan")
        means = (np.mean([cells[r][s][key] for s in seeds]) for r in (ref, pol))
        return len(seeds), "means {:.2f} / {:.2f}".format(*means), p
    t = mcnemar(
        np.array([bool(cells[ref][s][key]) for s in seeds]),
        np.array([bool(cells[pol][s][key]) for s in seeds]),
    )
    return len(seeds), f"{t.ref_events} / {t.policy_events}, b/c {t.b}/{t.c}", t.p_value


def secondary(cells: dict[str, dict[int, dict]]) -> list[str]:
    """The preregistered secondary family with raw and Holm-adjusted p-values."""
    rows = [
        (key, ref, pol, *paired_test(cells, key, ref, pol))
        for key, ref, pol in SECONDARY
        if ref in cells and pol in cells
    ]
    finite = [r[5] for r in rows if np.isfinite(r[5])]
    adjusted = iter(holm(finite)) if finite else iter(())
    lines = [
        "## Secondary tests (preregistered, Holm-corrected together)",
        "",
        "| # | outcome | reference | policy | pairs | reference / policy | p | Holm p |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for i, (key, ref, pol, n, summary, p) in enumerate(rows, 1):
        holm_p = next(adjusted) if np.isfinite(p) else float("nan")
        lines.append(f"| {i} | {key} | {ref} | {pol} | {n} | {summary} | {p:.3g} | {holm_p:.3g} |")
    return [*lines, ""]


def pooled(cells: dict[str, dict[int, dict]]) -> list[str]:
    """The primary comparison summed with session 11's (secondary; see the docstring)."""
    if not POOL_WITH.is_dir():
        return []
    old = [r for r in read_cells(POOL_WITH).values()]
    old_cells = {p: study9.by_seed(old, p) for p in (GATE, POOL_TWIN)}
    lines = ["## Pooled with session 11 (secondary)", ""]
    b_sum = c_sum = n_sum = 0
    for label, c, twin in (("session 11", old_cells, POOL_TWIN), ("session 12", cells, TWIN)):
        seeds = sorted(set(c[twin]) & set(c[GATE]))
        t = mcnemar(
            np.array([bool(c[twin][s][PRIMARY]) for s in seeds]),
            np.array([bool(c[GATE][s][PRIMARY]) for s in seeds]),
        )
        b_sum, c_sum, n_sum = b_sum + t.b, c_sum + t.c, n_sum + t.pairs
        lines.append(
            f"- {label}: {t.pairs} pairs, TTC < 1 s twin {t.ref_events}, gate "
            f"{t.policy_events}, b/c {t.b}/{t.c}, p = {t.p_value:.3g}"
        )
    p = float(binomtest(b_sum, b_sum + c_sum, 0.5).pvalue) if b_sum + c_sum else 1.0
    lines += [
        f"- pooled: {n_sum} pairs, b/c {b_sum}/{c_sum}, exact conditional p = {p:.3g}",
        "",
    ]
    return lines


def worst_moments(cells: dict[str, dict[int, dict]]) -> list[str]:
    """Per arm, the geometry of the worst TTC moment of its TTC < 1 s episodes, and how
    many of them found the ego standing (below 0.5 m/s) or in the fallback."""
    lines = [
        "## The worst TTC moment of the TTC < 1 s episodes",
        "",
        "| policy | episodes | rear / front / crossing / other | ego below 0.5 m/s | in fallback |",
        "|---|---|---|---|---|",
    ]
    for policy, rows in cells.items():
        deep = [m for m in rows.values() if m[PRIMARY]]
        geo = Counter(str(m.get("min_ttc_geometry", "")) for m in deep)
        other = len(deep) - sum(geo[g] for g in ("rear", "front", "crossing"))
        standing = sum(float(m.get("min_ttc_ego_speed_mps", np.nan)) < 0.5 for m in deep)
        fallback = sum(bool(m.get("min_ttc_in_fallback")) for m in deep)
        lines.append(
            f"| {policy} | {len(deep)} | {geo['rear']} / {geo['front']} / {geo['crossing']} / "
            f"{other} | {standing} | {fallback} |"
        )
    return [*lines, ""]


def main(folders: list[Path]) -> None:
    cells, lines = study11.load(folders, ORDER, HERE, TWIN, 12)
    if GATE in cells and TWIN in cells:
        lines += study11.primary(cells, TWIN, GATE)
    lines += secondary(cells)
    if GATE in cells and TWIN in cells:
        lines += pooled(cells)
    lines += worst_moments(cells)
    comparisons = [(TWIN, p) for p in (GATE, TASK, TRAJ)] + [
        (UNGATED, p) for p in (GATE, TASK, TRAJ, TWIN, FALLBACK, ORACLE)
    ]
    for ref, pol in comparisons:
        if ref in cells and pol in cells:
            lines += study9.section(cells, ref, pol)
    study11.finish(cells, lines, HERE)


if __name__ == "__main__":
    main([Path(a) for a in sys.argv[1:]])
