"""Write a :class:`~detectors.report.Report`: ``report.md``, one CSV per table, ``report.json``
and PNG figures (score histograms, cut-off curves)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from detectors.report import Report, Table


def _cell(x: float | None, digits: int = 3) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    if float(x).is_integer() and abs(x) >= 10:
        return str(int(x))
    return f"{x:.{digits}f}"


def table_markdown(t: Table) -> str:
    """The table as GitHub Markdown; (AUCOC, IS)-style pairs merged as "a/b"."""
    if t.pair_names:
        header = t.pair_names
        rows = []
        for name, cells in t.rows:
            merged = []
            for i in range(0, len(cells), 2):
                a, b = cells[i], cells[i + 1]
                d = t.digits
                merged.append(_cell(a, d) if b is None else f"{_cell(a, d)}/{_cell(b, d)}")
            rows.append((name, merged))
    else:
        header = t.columns
        rows = [(name, [_cell(c, t.digits) for c in cells]) for name, cells in t.rows]
    lines = [
        f"**{t.title}**",
        "",
        "| | " + " | ".join(header) + " |",
        "|---|" + "---|" * len(header),
    ]
    lines += [f"| {name} | " + " | ".join(cells) + " |" for name, cells in rows]
    return "\n".join(lines) + "\n"


def report_markdown(report: Report, figures: dict[str, list[str]] | None = None) -> str:
    """The whole report as Markdown, ending with the findings."""
    meta = report.meta
    out = [
        "# Failure detection report",
        "",
        f"In-distribution: **{meta['in_distribution']}**; data sets (by increasing shift): "
        f"{', '.join(meta['data_sets'])}; ensemble K = {meta['members']}"
        f"{', with EDL model' if meta['edl'] else ''}.",
        "",
        "Samples: target agents (full 3 s future and a maneuver label). AUROC takes the "
        "misclassified samples as positives; AUCOC is the mean height of the cut-off curve "
        "over r in [0, 0.999] (fraction of highest-score samples removed); the random row is "
        "its exact expectation (the overall mean); IS = (random - score) / (random - optimal). "
        "Trajectory errors in metres under the true maneuver; APE_z/FPE_z use the true "
        "maneuver (offline, as in the paper), 'online' the predicted one.",
        "",
    ]
    figs = figures or {}
    for t in report.tables:
        out.append(table_markdown(t))
        for path in figs.get(t.key, []):
            out.append(f"![{Path(path).stem}]({Path(path).name})\n")
    out += ["## The paper's findings on this data", ""]
    for f in report.findings:
        out.append(f"- **{f.verdict}**: {f.claim}. {f.evidence}.")
    return "\n".join(out) + "\n"


def report_json(report: Report) -> dict:
    return {
        "meta": report.meta,
        "tables": {t.key: t.to_json() for t in report.tables},
        "findings": [
            {"claim": f.claim, "verdict": f.verdict, "evidence": f.evidence}
            for f in report.findings
        ],
    }


def write_report(report: Report, out_dir: Path | str, figures: bool = True) -> dict[str, Path]:
    """Write everything into ``out_dir``; returns the main paths (``md``, ``json``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for t in report.tables:
        with open(out / f"{t.key}.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["", *t.columns])
            for name, cells in t.rows:
                w.writerow([name, *["" if c is None else repr(c) for c in cells]])
    fig_paths: dict[str, list[str]] = {}
    if figures:
        from detectors.figures import write_figures

        fig_paths = write_figures(report, out)
    md = out / "report.md"
    md.write_text(report_markdown(report, fig_paths))
    js = out / "report.json"
    js.write_text(json.dumps(report_json(report), indent=2, allow_nan=False) + "\n")
    return {"md": md, "json": js}
