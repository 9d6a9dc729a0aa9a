"""Tables mirroring the paper's Tables I-VI, and the paper's findings checked on our data.

Input: already computed per-data-set samples (:class:`~detectors.samples.EvalSet`), the first
in-distribution, the others shifted, listed by increasing shift (the last one is taken as the
largest shift). Output: a :class:`Report` of :class:`Table` s and findings; :mod:`detectors.
report_io` writes it as Markdown, CSV, JSON and PNG figures.

Per data set: Table I (AUROC, misclassified = positive) and Table III (AUCOC of accuracy) for
the ensemble scores, each member's DE / NMaP (against that member's own misclassifications)
and the EDL scores (against the EDL model's misclassifications); AURC in the same layout;
Table IV (trajectory stage AUCOC / IS per error and score, with the optimal and random rows;
APE_z / FPE_z use the true maneuver as in the paper, "APE_z online" the predicted one).
Across data sets: Table II (average scores), Table V (AUROC / AUCOC of the ensemble scores)
and Table VI (APE_z / FPE_z AUCOC / IS). With a calibration: alarm rates at its thresholds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from detectors.calibration import Calibration
from detectors.detector import FailureDetector
from detectors.evaluation import (
    auroc,
    cutoff_curve,
    maneuver_correct,
    summarize_cutoff,
    trajectory_errors,
)
from detectors.samples import EvalSet, check_compatible

ENS_SCORES = ("TE", "DE", "MI", "NMaP")
MEMBER_SCORES = ("DE", "NMaP")
EDL_SCORES = {"TE": "TE_edl", "DE": "DE_edl", "MI": "MI_edl", "NMaP": "NMaP_edl", "u": "u"}
MANEUVER_COLUMNS = ("TE", "DE", "MI", "NMaP", "u")
ADE_ERRORS = ("minADE_z", "meanADE_z", "ADE_z_avg")
FDE_ERRORS = ("minFDE_z", "meanFDE_z", "FDE_z_avg")
Z_ROW, AVG_ROW = "APE_z / FPE_z", "APE_avg / FPE_avg"
TRAJ_ROWS: tuple[tuple[str, str, str], ...] = (
    # (row label, score for ADE columns, score for FDE columns)
    (Z_ROW, "APE_z", "FPE_z"),
    (AVG_ROW, "APE_avg", "FPE_avg"),
    ("APE_all / FPE_all", "APE_all", "FPE_all"),
    ("APE_maxp / FPE_maxp", "APE_maxp", "FPE_maxp"),
    ("meanAPE / meanFPE", "meanAPE", "meanFPE"),
    ("APE_z / FPE_z online", "APE_z online", "FPE_z online"),
    *((n, n, n) for n in ("TE", "DE", "MI", "NMaP")),
)


@dataclass
class Table:
    """A titled table; ``None`` cells print as "-". With ``pairs``, columns come in
    (AUCOC, IS) pairs that Markdown shows as "a/b" under :attr:`pair_names`."""

    key: str
    title: str
    columns: list[str]
    rows: list[tuple[str, list[float | None]]] = field(default_factory=list)
    pair_names: list[str] | None = None
    digits: int = 3

    def add(self, name: str, cells: Sequence[float | None]) -> None:
        vals = [None if c is None else float(c) for c in cells]
        self.rows.append((name, [None if c is None or not math.isfinite(c) else c for c in vals]))

    def cell(self, row: str, column: str) -> float | None:
        col = self.columns.index(column)
        for name, cells in self.rows:
            if name == row:
                return cells[col]
        raise KeyError(row)

    def to_json(self) -> dict:
        return {
            "title": self.title,
            "columns": self.columns,
            "rows": {name: cells for name, cells in self.rows},
        }


@dataclass
class Finding:
    claim: str
    holds: bool | None  # None: not testable on this data
    evidence: str

    @property
    def verdict(self) -> str:
        return {True: "HOLDS", False: "DOES NOT HOLD", None: "NOT TESTABLE"}[self.holds]


@dataclass
class SetResult:
    """Everything computed for one data set (kept for figures)."""

    name: str
    num_samples: int
    correct: np.ndarray  # (M,) ensemble argmax == label
    scores: dict[str, np.ndarray]  # online (run-time) scores: ensemble, and EDL by their names
    traj_scores: dict[str, np.ndarray]  # Table IV rows: APE_z / FPE_z offline, "... online"
    errors: dict[str, np.ndarray]
    accuracy: float
    edl_correct: np.ndarray | None


@dataclass
class Report:
    tables: list[Table]
    findings: list[Finding]
    sets: list[SetResult]
    meta: dict

    def table(self, key: str) -> Table:
        return next(t for t in self.tables if t.key == key)


def _nan_none(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else x


def _maneuver_tables(es: EvalSet, ens: dict, correct: np.ndarray) -> tuple[Table, Table, Table]:
    t1 = Table(
        f"table1_auroc_{es.name}", f"AUROC (up) maneuver stage on {es.name}", list(MANEUVER_COLUMNS)
    )
    t3 = Table(
        f"table3_aucoc_{es.name}", f"AUCOC (up) maneuver stage on {es.name}", list(MANEUVER_COLUMNS)
    )
    ta = Table(
        f"aurc_{es.name}", f"AURC (down) maneuver stage on {es.name}", list(MANEUVER_COLUMNS)
    )

    def add_rows(row: str, scores: dict[str, np.ndarray], ok: np.ndarray) -> None:
        acc = ok.astype(np.float64)
        summary = summarize_cutoff("accuracy", acc, scores, higher_is_better=True)
        cols = [c if c in scores else None for c in MANEUVER_COLUMNS]
        t1.add(row, [None if c is None else _nan_none(auroc(scores[c], ~ok)) for c in cols])
        t3.add(row, [None if c is None else summary.aucoc[c] for c in cols])
        ta.add(row, [None if c is None else summary.aurc[c] for c in cols])

    add_rows("Ensemble", {n: ens[n] for n in ENS_SCORES}, correct)
    for k in range(es.ensemble.num_members):
        member = es.ensemble.member(k)
        vals = FailureDetector(MEMBER_SCORES).score(member).values
        add_rows(f"Model {k + 1}", dict(vals), maneuver_correct(member, es.label))
    if es.edl is not None:
        vals = FailureDetector(tuple(EDL_SCORES.values())).score(es.edl).values
        ok = maneuver_correct(es.edl, es.label)
        add_rows("EDL", {col: vals[name] for col, name in EDL_SCORES.items()}, ok)
    return t1, t3, ta


def _trajectory_table(es: EvalSet, scores: dict, errors: dict) -> Table:
    names = [*ADE_ERRORS, *FDE_ERRORS]
    cols = [f"{e} {what}" for e in names for what in ("AUCOC", "IS")]
    t4 = Table(
        f"table4_traj_{es.name}",
        f"AUCOC (down) / IS (up) trajectory stage on {es.name}",
        cols,
        pair_names=names,
    )
    summaries = {}
    for err in names:
        column = 1 if err in ADE_ERRORS else 2  # APE scores rank ADE errors, FPE scores FDE
        use = {row[0]: scores[row[column]] for row in TRAJ_ROWS}
        summaries[err] = summarize_cutoff(err, errors[err], use, higher_is_better=False)
    for label in ("Optimal", "Random", *[row[0] for row in TRAJ_ROWS]):
        cells: list[float | None] = []
        for err in names:
            s = summaries[err]
            if label == "Optimal":
                cells += [s.optimal, None]
            elif label == "Random":
                cells += [s.random, None]
            else:
                cells += [s.aucoc[label], s.improvement[label]]
        t4.add(label, cells)
    return t4


def evaluate_sets(sets: Sequence[EvalSet], calibration: Calibration | None = None) -> Report:
    """Compute every table and finding for the data sets (the first in-distribution)."""
    check_compatible(sets)
    tables: list[Table] = []
    results: list[SetResult] = []
    per_set_tables: dict[str, dict[str, Table]] = {}
    for es in sets:
        ens = dict(FailureDetector().score(es.ensemble).values)
        offline = FailureDetector(["APE_z", "FPE_z"]).score(es.ensemble, es.label)
        traj_scores = dict(ens)
        traj_scores["APE_z online"], traj_scores["FPE_z online"] = ens["APE_z"], ens["FPE_z"]
        traj_scores["APE_z"], traj_scores["FPE_z"] = offline["APE_z"], offline["FPE_z"]
        correct = maneuver_correct(es.ensemble, es.label)
        errors = trajectory_errors(es.ensemble.traj, es.future, es.label)
        t1, t3, ta = _maneuver_tables(es, ens, correct)
        t4 = _trajectory_table(es, traj_scores, errors)
        per_set_tables[es.name] = {"t1": t1, "t3": t3, "aurc": ta, "t4": t4}
        tables += [t1, t3, ta, t4]
        scores, edl_correct = dict(ens), None
        if es.edl is not None:
            scores.update(FailureDetector(tuple(EDL_SCORES.values())).score(es.edl).values)
            edl_correct = maneuver_correct(es.edl, es.label)
        results.append(
            SetResult(
                es.name,
                es.num_samples,
                correct,
                scores,
                traj_scores,
                errors,
                float(correct.mean()),
                edl_correct,
            )
        )

    t2 = Table(
        "table2_mean_scores",
        "Average uncertainty per data set (ensemble; u from EDL)",
        ["samples", "accuracy", *ENS_SCORES, "u", "minADE_z", "meanADE_z"],
        digits=4,
    )
    t5 = Table(
        "table5_shift_auroc_aucoc",
        "AUROC (up) / AUCOC (up) ensemble maneuver scores",
        [f"{s} {w}" for s in ENS_SCORES for w in ("AUROC", "AUCOC")],
        pair_names=list(ENS_SCORES),
    )
    t6_cols = [*ADE_ERRORS, *FDE_ERRORS]
    t6 = Table(
        "table6_shift_traj",
        "AUCOC (down) / IS (up) of APE_z (ADE) and FPE_z (FDE)",
        [f"{e} {w}" for e in t6_cols for w in ("AUCOC", "IS")],
        pair_names=t6_cols,
    )
    for r in results:
        u = r.scores.get("u")  # from the EDL model
        t2.add(
            r.name,
            [
                r.num_samples,
                r.accuracy,
                *[r.scores[n].mean() for n in ENS_SCORES],
                None if u is None else u.mean(),
                r.errors["minADE_z"].mean(),
                r.errors["meanADE_z"].mean(),
            ],
        )
        t1, t3 = per_set_tables[r.name]["t1"], per_set_tables[r.name]["t3"]
        t5.add(
            r.name,
            [v for n in ENS_SCORES for v in (t1.cell("Ensemble", n), t3.cell("Ensemble", n))],
        )
        t4 = per_set_tables[r.name]["t4"]
        t6.add(r.name, [t4.cell(Z_ROW, c) for c in t6.columns])
    tables = [t2, t5, t6, *tables]
    if calibration is not None:
        tables.append(_alarm_table(results, calibration))
    findings = check_findings(results, per_set_tables, t2)
    meta = {
        "data_sets": [s.name for s in sets],
        "in_distribution": sets[0].name,
        "largest_shift": sets[-1].name,
        "members": sets[0].ensemble.num_members,
        "edl": sets[0].edl is not None,
    }
    return Report(tables, findings, results, meta)


def _alarm_table(results: list[SetResult], cal: Calibration) -> Table:
    names = [n for n in cal.thresholds if n in results[0].scores]
    cols = [f"{n} {w}" for n in names for w in ("alarm rate", "failure recall")]
    t = Table(
        "alarms",
        f"Alarms at thresholds calibrated for {cal.rate:.0%} false alarms "
        "(recall: share of misclassified samples that alarm)",
        cols,
    )
    for r in results:
        cells = []
        for n in names:
            alarm = r.scores[n] > cal.thresholds[n]
            edl_score = n in EDL_SCORES.values() and r.edl_correct is not None
            fails = ~(r.edl_correct if edl_score else r.correct)
            cells += [alarm.mean(), alarm[fails].mean() if fails.any() else None]
        t.add(r.name, cells)
    return t


def _fmt(x: float | None) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.3f}"


def check_findings(results: list[SetResult], per_set: dict, t2: Table) -> list[Finding]:
    """The paper's five findings, each HOLDS / DOES NOT HOLD with the numbers."""
    idn = results[0].name
    out = []
    t1 = per_set[idn]["t1"]
    members = [r for r, _ in t1.rows if r.startswith("Model")]
    parts, wins = [], []
    for s in MEMBER_SCORES:
        e = t1.cell("Ensemble", s)
        m = [x for x in (t1.cell(r, s) for r in members) if x is not None]
        if e is None or not m:
            wins.append(None)
            continue
        wins.append(e > float(np.mean(m)))
        parts.append(
            f"{s} AUROC ensemble {_fmt(e)} vs members mean {_fmt(float(np.mean(m)))}"
            f" (best member {_fmt(max(m))})"
        )
    holds = None if None in wins else all(wins)
    out.append(
        Finding(
            "Ensemble scores beat single-member scores (AUROC, in-distribution)",
            holds,
            "; ".join(parts) or "no misclassified samples",
        )
    )

    if len(results) < 2:
        out.append(Finding("MI is higher on shifted data", None, "needs a shifted data set"))
    else:
        mi = {r: t2.cell(r, "MI") for r, _ in t2.rows}
        base = mi[idn]
        ok = all(mi[r.name] > base for r in results[1:])
        out.append(
            Finding(
                "MI is higher on shifted data", ok, ", ".join(f"{k} {v:.4f}" for k, v in mi.items())
            )
        )

    t4 = per_set[idn]["t4"]
    parts, ok = [], True
    for err in (*ADE_ERRORS, *FDE_ERRORS):
        a, b = t4.cell(Z_ROW, f"{err} IS"), t4.cell(AVG_ROW, f"{err} IS")
        ok = ok and a is not None and b is not None and a > b
        parts.append(f"{err} IS {_fmt(a)} vs {_fmt(b)}")
    out.append(
        Finding("APE_z / FPE_z beat APE_avg / FPE_avg (IS, in-distribution)", ok, "; ".join(parts))
    )

    parts, ok = [], True
    for err in (*ADE_ERRORS, *FDE_ERRORS):
        a = t4.cell(Z_ROW, f"{err} IS")
        man = [t4.cell(s, f"{err} IS") for s in ENS_SCORES]
        best = max((x for x in man if x is not None), default=None)
        ok = ok and a is not None and best is not None and a > best
        parts.append(f"{err} IS {_fmt(a)} vs best maneuver score {_fmt(best)}")
    out.append(
        Finding(
            "Trajectory scores beat maneuver scores for trajectory failures", ok, "; ".join(parts)
        )
    )

    if len(results) < 2:
        out.append(Finding("AUROC drops under the largest shift", None, "needs a shifted data set"))
    else:
        last = results[-1].name
        a0, a1 = per_set[idn]["t1"], per_set[last]["t1"]
        parts, ok = [], True
        for s in ("TE", "NMaP"):
            x, y = a0.cell("Ensemble", s), a1.cell("Ensemble", s)
            ok = ok and x is not None and y is not None and y < x
            parts.append(f"{s} AUROC {idn} {_fmt(x)} -> {last} {_fmt(y)}")
        out.append(Finding(f"AUROC drops under the largest shift ({last})", ok, "; ".join(parts)))
    return out


def cutoff_curves(result: SetResult) -> dict[str, dict[str, np.ndarray]]:
    """Cut-off curves for the figures: maneuver accuracy and meanADE_z, with optimal/random."""
    from detectors.evaluation import optimal_curve, random_curve

    acc = result.correct.astype(np.float64)
    man = {n: cutoff_curve(acc, result.scores[n]) for n in ENS_SCORES}
    man["optimal"], man["random"] = optimal_curve(acc, True), random_curve(acc)
    err = result.errors["meanADE_z"]
    traj = {n: cutoff_curve(err, result.traj_scores[n]) for n in ("APE_z", "APE_avg", "TE")}
    traj["optimal"], traj["random"] = optimal_curve(err, False), random_curve(err)
    return {"accuracy": man, "meanADE_z": traj}
