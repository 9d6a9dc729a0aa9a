"""``predguard sweep --share-warmup --end-after-cleared-s``: the options reach the cells, the
CSV and the report, and a folder keeps one margin."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from sim.cli.app import main


def test_sweep_shares_the_warm_up_and_ends_after_the_crossing(tmp_path: Path, capsys) -> None:
    scenario = tmp_path / "short.toml"  # no traffic: the ego crosses at once
    scenario.write_text('backend = "sumo"\n[episode]\nwarmup_s = 5.0\nduration_s = 30.0\n')
    out = tmp_path / "sw"
    base = ["sweep", str(scenario), "--predictor", "kinematic", "--levels", "0", "--seeds", "1"]
    base += ["--policies", "ungated,fallback", "--out", str(out)]
    assert main([*base, "--share-warmup", "--end-after-cleared-s", "1"]) == 0
    rows = list(csv.DictReader((out / "cells.csv").open()))
    assert [r["policy"] for r in rows] == ["fallback", "ungated"]
    for r in rows:
        assert (r["warmup"], r["end_after_cleared_s"], r["ended"]) == ("shared", "1.0", "cleared")
        # the episode's steps: from the ego's first step to 1 s after it crossed
        assert float(r["duration_s"]) == pytest.approx(float(r["time_to_cross_s"]) + 1.1)
    assert "Episodes end 1 s after the ego cleared the junction" in (out / "report.md").read_text()
    assert json.loads((out / "sweep.json").read_text())["end_after_cleared_s"] == 1.0
    capsys.readouterr()
    # the same folder with another margin (here: none) is another sweep
    assert main(base) == 2
    assert "another end_after_cleared_s" in capsys.readouterr().err


def test_sweep_first_seed_runs_a_held_out_block(tmp_path: Path, capsys) -> None:
    """``--first-seed F --seeds N`` runs seeds F..F+N-1, and refuses a block past the range."""
    scenario = tmp_path / "short.toml"
    scenario.write_text('backend = "sumo"\n[episode]\nwarmup_s = 5.0\nduration_s = 5.0\n')
    out = tmp_path / "held_out"
    args = ["sweep", str(scenario), "--predictor", "kinematic", "--levels", "0", "--seeds", "2"]
    args += ["--first-seed", "300", "--policies", "ungated", "--out", str(out)]
    assert main(args) == 0
    rows = list(csv.DictReader((out / "cells.csv").open()))
    assert sorted(int(r["seed"]) for r in rows) == [300, 301]
    capsys.readouterr()
    too_far = [*args[:-1], str(tmp_path / "x"), "--first-seed", str(2**31 - 1)]
    assert main(too_far) == 2
    assert "exceeds" in capsys.readouterr().err
