"""``predguard run`` with the paper's other two predictor families: gated by a trajectory
score on their own thresholds, recorded, in a few simulated seconds."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sim.cli.app import main
from tests.fakes.recording import read_back, verify


@pytest.mark.parametrize("family", ["trajectron", "pgp"])
def test_a_gated_recorded_run_of_each_sampling_family(
    family: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    short = tmp_path / "short.toml"
    short.write_text('backend = "sumo"\n[episode]\nwarmup_s = 5.0\nduration_s = 8.0\n')
    rrd = tmp_path / f"{family}.rrd"
    args = ["run", str(short), "--predictor", family, "--policy", "gated:meanAPE"]
    assert main([*args, "--record", str(rrd), "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["policy"] == "gated:meanAPE" and 0.0 <= metrics["gate_fallback_fraction"] <= 1
    result = verify(rrd)
    assert result.returncode == 0, result.stderr
    data = read_back(rrd)
    # each member's modes drawn by rank (their modes are not aligned across members)
    assert "/pred/members/rank_1" in data and data["/pred/mean"]["batches"]
