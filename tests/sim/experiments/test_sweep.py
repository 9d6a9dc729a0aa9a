"""Sweeps: resume skips finished cells, failures are recorded, Ray agrees with processes."""

from __future__ import annotations

import csv
import json
import math

import pytest

from detectors.calibration import Calibration
from sim.errors import SimError
from sim.experiments.spec import RunSpec
from sim.experiments.sweep import run_sweep
from sim.experiments.sweep_cells import read_cells
from sim.experiments.sweep_report import t_interval

PRED = "tests.fakes.sim:ConstantVelocityPredictor"
SHORT = {"warmup_s": 10.0, "duration_s": 3.0}
SCENARIO = "scenarios/presets/sumo_cross.toml"


@pytest.fixture
def cal_dir(tmp_path):
    d = tmp_path / "cal"
    d.mkdir()
    Calibration(thresholds={"TE": 0.9}, rate=0.05, num_samples=0).save(d)
    return d


def sweep(out, cal_dir, **kw):
    spec = RunSpec(
        SCENARIO,
        predictor=kw.pop("predictor", PRED),
        calibration=str(cal_dir),
        overrides=kw.pop("overrides", SHORT),
    )
    return run_sweep(
        spec,
        kw.pop("levels", [0.0]),
        kw.pop("seeds", 1),
        kw.pop("policies", ["ungated", "gated:TE", "random:auto"]),
        out,
        progress=False,
        **kw,
    )


def test_sweep_resume_skips_finished_cells_and_records_failures(tmp_path, cal_dir):
    out = tmp_path / "sw"
    first = sweep(out, cal_dir)
    assert len(first) == 3 and all(r["status"] == "ok" for r in first)
    # every cell carries its wall-clock span (the sweep's timeline), covering its run time
    for r in first:
        assert r["finished_at"] - r["started_at"] >= r["timings"]["total"] > 0
        # provenance of every cell: the fake predictor has no weights and no inference tag
        assert r["inference"] == r["provenance"]["inference"] == "unknown"
        assert r["provenance"]["weights_sha256"] == {}
        assert r["provenance"]["calibration_sha256"] is not None
        assert "numpy" in r["provenance"]["versions"]
    assert len({r["provenance"]["scenario_sha256"] for r in first}) == 1  # one level
    auto = next(r for r in first if r["policy"] == "random:auto")
    gated = next(r for r in first if r["policy"] == "gated:TE")
    assert auto["resolved_policy"] == f"random:{gated['metrics']['gate_fallback_fraction']:.6f}"
    for name in (
        "cells.csv",
        "report.md",
        "collision_vs_shift.png",
        "time_to_cross_s_vs_shift.png",
    ):
        assert (out / name).is_file()
    rows = list(csv.DictReader((out / "cells.csv").open()))
    assert [r["inference"] for r in rows] == ["unknown"] * 3
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "cells").glob("*.json")}
    (out / "cells" / "L0_s0_ungated.json").unlink()
    again = sweep(out, cal_dir)
    assert len(again) == 3
    for p in (out / "cells").glob("*.json"):
        if p.name != "L0_s0_ungated.json":
            assert p.stat().st_mtime_ns == stamps[p.name], "a finished cell was re-run"
    # a predictor that cannot be built fails before any cell
    with pytest.raises(SimError, match="no_such_module"):
        sweep(tmp_path / "nope", cal_dir, predictor="no_such_module:X", policies=["ungated"])
    # a cell that fails inside its worker is recorded and the others still run
    failing = "tests.sim.experiments.faulty:FailingInWorker"
    bad = sweep(tmp_path / "bad", cal_dir, predictor=failing, policies=["ungated"])
    assert bad[0]["status"] == "error" and "injected predictor fault" in bad[0]["error"]
    assert "Failed cells" in (tmp_path / "bad" / "report.md").read_text()


def test_bad_sweep_arguments(tmp_path, cal_dir):
    with pytest.raises(SimError, match="random:auto needs"):
        sweep(tmp_path / "x", cal_dir, policies=["ungated", "random:auto"])
    with pytest.raises(SimError, match="random:auto=task:TE needs"):
        sweep(tmp_path / "x", cal_dir, policies=["gated:TE", "random:auto=task:TE"])
    with pytest.raises(SimError, match="valid policies"):
        sweep(tmp_path / "x", cal_dir, policies=["gated:NOPE"])
    with pytest.raises(SimError, match="valid policies"):
        sweep(tmp_path / "x", cal_dir, policies=["task:NOPE"])


def test_task_policy_and_its_random_twin(tmp_path, cal_dir):
    """task:TE runs in a sweep (with gated:TE's threshold: no task:TE calibrated), its twin
    random:auto=task:TE at its rate, and the report answers with both."""
    out = tmp_path / "task"
    pols = ["ungated", "gated:TE", "task:TE", "random:auto", "random:auto=task:TE", "random:spell"]
    recs = {r["policy"]: r for r in sweep(out, cal_dir, policies=pols)}
    g = recs["gated:TE"]["metrics"]
    spell = g["gate_fallback_fraction"] * g["duration_s"] / g["gate_activations"]
    assert g["gate_activations"] > 0  # else the spell below is the default, not a match
    spell_twin = recs["random:spell"]["resolved_policy"]
    assert spell_twin == f"random:{g['gate_fallback_fraction']:.6f}:{max(spell, 0.1):.3f}"
    assert all(r["status"] == "ok" for r in recs.values())
    task = recs["task:TE"]["metrics"]["gate_fallback_fraction"]
    gated = recs["gated:TE"]["metrics"]["gate_fallback_fraction"]
    assert recs["random:auto=task:TE"]["resolved_policy"] == f"random:{task:.6f}"
    assert recs["random:auto"]["resolved_policy"] == f"random:{gated:.6f}"
    assert task <= gated  # the same threshold over fewer agents (and the same traffic)
    report = (out / "report.md").read_text()
    assert "| 0 | task:TE | random:auto=task:TE | n/a | n/a |" in report  # no oracle: no IS_cl
    assert "## Does the gate beat chance?" in report and (out / "stats.csv").is_file()


def test_ray_executor_agrees_with_local(tmp_path, cal_dir):
    kw = dict(levels=[0.5], seeds=2, policies=["gated:TE"], workers=2)
    local = sweep(tmp_path / "local", cal_dir, executor="local", **kw)
    ray_ = sweep(tmp_path / "ray", cal_dir, executor="ray", **kw)
    a = {f"{r['seed']}/{r['policy']}": r["metrics"] for r in local}
    b = {f"{r['seed']}/{r['policy']}": r["metrics"] for r in ray_}
    assert a.keys() == b.keys() and len(a) == 2
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    assert len(read_cells(tmp_path / "ray")) == 2


def test_intervals():
    # Student t: t(0.975, 2) = 4.3027; t(0.975, 40) = 2.0211 (beyond any short table)
    m, lo, hi = t_interval([1.0, 2.0, 3.0], bounds=(-math.inf, math.inf))
    assert m == 2.0 and lo == pytest.approx(2 - 4.3027 / 3**0.5, abs=1e-4)
    assert hi == pytest.approx(2 + 4.3027 / 3**0.5, abs=1e-4)
    x = [0.0, 2.0] * 20 + [1.0]  # 41 values: mean 1, sample sd sqrt(40/40) = 1
    m, lo, hi = t_interval(x, bounds=(-math.inf, math.inf))
    assert m == pytest.approx(1.0) and hi - m == pytest.approx(2.0211 / 41**0.5, abs=1e-4)
    assert t_interval([5.0]) == (5.0, 5.0, 5.0)
    assert all(math.isnan(v) for v in t_interval([math.nan, math.inf]))
    # a non-negative quantity's interval stops at 0; a fraction's at 1
    assert t_interval([1.0, 2.0, 3.0])[1] == 0.0
    assert t_interval([0.9, 1.0, 0.2], bounds=(0.0, 1.0))[2] == 1.0


def test_a_cell_does_not_depend_on_the_cells_run_before_it(tmp_path, cal_dir):
    # At shift 1 SUMO's drivers ignore right of way at random (jmIgnoreFoeProb), drawn while
    # SUMO iterates a map keyed by vehicle pointers: in a process that had run another
    # episode, the same cell gave other traffic. Every cell runs in a fresh process.
    kw = dict(levels=[1.0], policies=["ungated"], workers=1)
    long = {"warmup_s": 30.0, "duration_s": 60.0}
    after = sweep(tmp_path / "after", cal_dir, seeds=[0, 1], overrides=long, **kw)
    alone = sweep(tmp_path / "alone", cal_dir, seeds=[1], overrides=long, **kw)
    a = next(r for r in after if r["seed"] == 1)["metrics"]
    b = alone[0]["metrics"]
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
