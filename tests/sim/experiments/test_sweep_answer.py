"""The report's answer on a hand-built sweep: counts, pairing, random twins, IS_cl, power."""

from __future__ import annotations

import csv
import math

import pytest

from sim.experiments.paired_stats import (
    mcnemar_power,
    min_detectable_drop,
    min_detectable_halving,
)
from sim.experiments.sweep_answer import answer_markdown, answer_rows, random_twins
from sim.experiments.sweep_report import write_report

POLICIES = ["ungated", "gated:TE", "task:TE", "random:auto", "random:auto=task:TE", "oracle"]
# collisions per seed 0..9 (1 = collided); seed 9 of task:TE failed (not paired)
COLLIDED = {
    "ungated": [1, 1, 1, 1, 1, 1, 0, 0, 0, 0],
    "gated:TE": [1, 1, 0, 0, 0, 0, 0, 0, 0, 1],
    "task:TE": [1, 0, 0, 0, 0, 0, 0, 0, 0, None],
    "random:auto": [1, 1, 1, 1, 0, 0, 0, 0, 0, 0],
    "random:auto=task:TE": [1, 1, 1, 1, 1, 0, 0, 0, 0, 0],
    "oracle": [0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
}


def records() -> list[dict]:
    out = []
    for pol, hits in COLLIDED.items():
        for seed, hit in enumerate(hits):
            if hit is None:
                out.append({"level": 1.0, "seed": seed, "policy": pol, "status": "error"})
                continue
            lead = 2.0 + seed if pol.startswith(("gated", "task")) and seed < 4 else math.nan
            m = {"collision": bool(hit), "ttc_breach": bool(hit) or seed == 8}
            m["detection_lead_s"] = lead
            out.append({"level": 1.0, "seed": seed, "policy": pol, "status": "ok", "metrics": m})
    return out


def test_twins_rows_and_tests():
    assert random_twins(POLICIES) == {"gated:TE": "random:auto", "task:TE": "random:auto=task:TE"}
    rows = {r["policy"]: r for r in answer_rows(records(), [1.0], POLICIES)}
    gated, task = rows["gated:TE"], rows["task:TE"]
    assert gated["n"] == 10 and task["n"] == 9
    assert gated["collision"][0] == pytest.approx(0.3)
    # gated vs ungated on 10 pairs: ungated only on seeds 2-5 (b = 4), gated only on 9 (c = 1)
    t = gated["collision_vs_ungated"]
    assert (t.pairs, t.b, t.c) == (10, 4, 1) and t.p_value == pytest.approx(0.375)
    # task vs its own twin on the 9 seeds both finished: twin only on 1-4 (b = 4), c = 0
    t = task["collision_vs_random"]
    assert task["twin"] == "random:auto=task:TE" and (t.pairs, t.b, t.c) == (9, 4, 0)
    assert t.p_value == pytest.approx(2 * 0.5**4)
    # IS_cl on the 9 seeds of all three: random 5/9, task 1/9, oracle 0 -> (5 - 1) / 5
    s = task["collision_is_cl"]
    assert s.pairs == 9 and s.defined and s.value == pytest.approx(0.8)
    assert task["lead"] == (4, pytest.approx(3.5), pytest.approx(3.5))  # leads 2, 3, 4, 5
    assert "twin" not in rows["ungated"] and "collision_vs_ungated" not in rows["ungated"]
    # TTC breach: seed 8 breaches under every policy (concordant): no effect on the test
    assert rows["oracle"]["ttc_breach_vs_ungated"].b == 6


def test_report_sections_and_stats_csv(tmp_path):
    recs = records()
    lines = answer_markdown(recs, [1.0], POLICIES)
    text = "\n".join(lines)
    assert "## Does the gate beat chance?" in text and "## Power" in text
    # task's twin collided on 4 seeds task did not, task on none: p = 0.125, no verdict
    assert (
        "- level 1, task:TE vs random:auto=task:TE: collisions: not shown to differ from "
        "chance (4/0 p=0.125)" in text
    )
    assert "| 1 | task:TE | random:auto=task:TE | 0.80 [" in text
    n = 9  # the smallest paired count at the level
    p_ind = min_detectable_halving(n)
    assert f"only from p = {p_ind:.1%}" in text or "p = no rate up to 100%" in text
    power = mcnemar_power(n, 0.6, 0.3)
    assert f"At ungated's 60.0% the power to detect its halving is {power:.2f}." in text
    # TTC breach under random:auto: seeds 0-3 collided, seed 8 breached: 5 of 10
    d = min_detectable_drop(10, 0.5)  # gated:TE and its twin both finished all 10 seeds
    drop = "no drop" if math.isnan(d) else f"a drop of {100 * d:.0f} points or more"
    assert (
        f"TTC < 1.5 s, gated:TE vs random:auto (10 paired seeds): from the twin's 50.0%, {drop}"
        in text
    )
    write_report(tmp_path, recs, levels=[1.0], policies=POLICIES)
    assert "Clopper-Pearson" in (tmp_path / "report.md").read_text()
    rows = list(csv.DictReader((tmp_path / "stats.csv").open()))
    assert [r["policy"] for r in rows] == POLICIES
    task = next(r for r in rows if r["policy"] == "task:TE")
    assert task["collision_vs_random_b"] == "4" and task["collision_is_cl_defined"] == "True"
    assert float(task["collision_is_cl"]) == pytest.approx(0.8)


def test_verdicts():
    from sim.experiments.paired_stats import McNemar
    from sim.experiments.sweep_answer import verdict

    assert verdict(McNemar(40, 10, 1, 10, 1, 0.0117)) == "beats chance"
    assert verdict(McNemar(40, 0, 6, 0, 6, 0.03125)) == "worse than chance"
    assert verdict(McNemar(40, 2, 5, 2, 5, 0.45)) == "not shown to differ from chance"
    assert verdict(None) == "not compared"


def test_is_cl_undefined_when_oracle_equals_random():
    recs = [r for r in records() if r["policy"] != "oracle"]
    for r in records():
        if r["policy"] == "random:auto":
            recs.append({**r, "policy": "oracle"})  # the oracle does as random does
    rows = {r["policy"]: r for r in answer_rows(recs, [1.0], POLICIES)}
    assert not rows["gated:TE"]["collision_is_cl"].defined
    assert "undefined (R-O +0.00" in "\n".join(answer_markdown(recs, [1.0], POLICIES))
