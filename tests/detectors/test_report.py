"""The report end to end on synthetic predictions: tables, findings, files."""

import csv
import json

import numpy as np
import pytest

from detectors.base import DetectorError
from detectors.calibration import calibrate
from detectors.detector import FailureDetector
from detectors.report import evaluate_sets
from detectors.report_io import write_report
from detectors.samples import EvalSet


def test_report_tables_and_findings(make_set, tmp_path):
    sets = [
        make_set("id", seed=0),
        make_set("mild", shift=0.3, seed=1),
        make_set("strong", shift=0.8, seed=2),
    ]
    ens_scores = FailureDetector().score(sets[0].ensemble).values
    edl_scores = FailureDetector(["u"]).score(sets[0].edl).values
    cal = calibrate({**ens_scores, **edl_scores}, rate=0.05)
    report = evaluate_sets(sets, calibration=cal)
    keys = {t.key for t in report.tables}
    for ds in ("id", "mild", "strong"):
        assert {f"table1_auroc_{ds}", f"table3_aucoc_{ds}", f"table4_traj_{ds}"} <= keys
    assert {"table2_mean_scores", "table5_shift_auroc_aucoc", "table6_shift_traj", "alarms"} <= keys
    t1 = report.table("table1_auroc_id")
    assert [r for r, _ in t1.rows] == ["Ensemble", *[f"Model {k}" for k in range(1, 6)], "EDL"]
    assert t1.cell("Ensemble", "u") is None and t1.cell("Model 1", "TE") is None
    assert 0.6 < t1.cell("Ensemble", "TE") <= 1.0  # scores carry signal on this data
    assert t1.cell("EDL", "u") is not None
    t4 = report.table("table4_traj_id")
    assert t4.cell("Optimal", "meanADE_z AUCOC") < t4.cell("APE_z / FPE_z", "meanADE_z AUCOC")
    assert t4.cell("APE_z / FPE_z", "meanADE_z AUCOC") < t4.cell("Random", "meanADE_z AUCOC")
    assert 0 < t4.cell("APE_z / FPE_z", "meanADE_z IS") < 1
    alarms = report.table("alarms")
    assert abs(alarms.cell("id", "TE alarm rate") - 0.05) < 0.02  # calibrated on "id"
    assert alarms.cell("strong", "TE alarm rate") > alarms.cell("id", "TE alarm rate")
    t2 = report.table("table2_mean_scores")
    assert t2.cell("strong", "accuracy") < t2.cell("id", "accuracy")
    verdicts = {f.claim.split(" (")[0]: f for f in report.findings}
    assert len(report.findings) == 5
    assert all(f.verdict in ("HOLDS", "DOES NOT HOLD") for f in report.findings)
    # the synthetic shift raises member disagreement and lowers separability
    assert verdicts["MI is higher on shifted data"].holds
    assert "id" in verdicts["MI is higher on shifted data"].evidence

    paths = write_report(report, tmp_path)
    md = paths["md"].read_text()
    assert "## The paper's findings on this data" in md
    assert md.count("**HOLDS**") + md.count("**DOES NOT HOLD**") == 5
    assert "| Ensemble |" in md
    assert (tmp_path / "fig3_hist_id.png").stat().st_size > 1000
    assert (tmp_path / "fig4_cutoff_strong.png").stat().st_size > 1000
    assert "fig4_cutoff_id.png" in md
    data = json.loads(paths["json"].read_text())
    assert data["meta"]["largest_shift"] == "strong"
    with open(tmp_path / "table1_auroc_id.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["", "TE", "DE", "MI", "NMaP", "u"]
    assert float(rows[1][1]) == pytest.approx(t1.cell("Ensemble", "TE"))


def test_single_data_set_marks_shift_findings_not_testable(make_set):
    report = evaluate_sets([make_set("id", m=200)])
    verdicts = [f.verdict for f in report.findings]
    assert verdicts.count("NOT TESTABLE") == 2


def test_incompatible_sets_are_one_clear_error(make_set):
    a = make_set("a", m=100)
    b = make_set("b", m=100, k=3)
    with pytest.raises(DetectorError, match="data set b has K=3 ensemble members, a has K=5"):
        evaluate_sets([a, b])
    bad = EvalSet("c", a.ensemble, a.label, a.future[:, :3], a.edl)
    with pytest.raises(DetectorError, match="data set c: future must be"):
        evaluate_sets([bad])
    no_edl = EvalSet("d", a.ensemble, a.label, a.future)
    with pytest.raises(DetectorError, match="differ in having EDL"):
        evaluate_sets([a, no_edl])


def test_no_misclassified_samples_gives_na_not_nan(make_set):
    s = make_set("easy", m=100)
    label = np.argmax(s.ensemble.probs.mean(0), -1)
    easy = EvalSet("easy", s.ensemble, label, s.future)
    report = evaluate_sets([easy])
    assert report.table("table1_auroc_easy").cell("Ensemble", "TE") is None
    assert report.findings[0].verdict == "NOT TESTABLE"
