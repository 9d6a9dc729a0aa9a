"""Sweeps under faults (issue 14, item 6): a dead worker is a failed cell and the sweep goes
on; resuming into another sweep's folder is refused; cell keys are exact; a corrupt cell file
is run again; bad arguments fail before the first cell; an unreachable Ray address fails fast.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from predictors.base import PredictorError
from sim.errors import SimError
from sim.experiments.spec import RunSpec
from sim.experiments.sweep import run_sweep
from sim.experiments.sweep_cells import Cell, read_cells
from sim.experiments.sweep_executors import WORKER_DIED, check_ray_address
from sim.experiments.sweep_folder import SWEEP_MANIFEST, claim_folder

ROOT = Path(__file__).resolve().parents[3]
PRED = "tests.fakes.sim:ConstantVelocityPredictor"
SHORT = {"warmup_s": 5.0, "duration_s": 2.0}
SCENARIO = "scenarios/presets/sumo_cross.toml"


def _spec(**kw) -> RunSpec:
    return RunSpec(SCENARIO, predictor=PRED, overrides=kw.pop("overrides", SHORT), **kw)


def test_cell_keys_are_exact_in_the_level() -> None:
    a, b = Cell(0.1234561, 0, "ungated"), Cell(0.1234564, 0, "ungated")
    assert a.key != b.key
    assert Cell(0.5, 3, "gated:TE").key == "L0.5_s3_gated_TE"
    assert Cell(1.0, 0, "ungated").key == "L1_s0_ungated"


def test_corrupt_cell_file_is_run_again_with_a_warning(tmp_path, capsys) -> None:
    out = tmp_path / "sw"
    run_sweep(_spec(), [0.0], 1, ["ungated"], out, progress=False, report=False)
    (cell,) = (out / "cells").glob("*.json")
    cell.write_text('{"status": "ok", "lev')  # a torn write
    capsys.readouterr()
    records = run_sweep(_spec(), [0.0], 1, ["ungated"], out, progress=False, report=False)
    assert "unreadable; running that cell again" in capsys.readouterr().err
    assert [r["status"] for r in records] == ["ok"]
    assert json.loads(cell.read_text())["status"] == "ok"


def test_resume_into_another_sweep_is_refused(tmp_path) -> None:
    out = tmp_path / "sw"
    run_sweep(_spec(), [0.0], 1, ["ungated"], out, progress=False, report=False)
    manifest = json.loads((out / SWEEP_MANIFEST).read_text())
    assert set(manifest["scenario_sha256"]) == {"0"} and manifest["predictor"] == PRED
    other = _spec(overrides={"warmup_s": 5.0, "duration_s": 3.0})
    with pytest.raises(SimError, match="another overrides"):
        run_sweep(other, [0.0], 1, ["ungated"], out, progress=False, report=False)
    for key, value in (
        ("code", {"predguard": "0", "git_commit": "x"}),
        ("weights_sha256", {"a": "b"}),
    ):
        with pytest.raises(SimError, match=f"another {key}"):
            claim_folder(out, {**manifest, key: value})
    changed = {**manifest, "scenario_sha256": {"0": "0" * 64}}
    with pytest.raises(SimError, match="another resolved scenario at level 0"):
        claim_folder(out, changed)
    (out / SWEEP_MANIFEST).unlink()
    with pytest.raises(SimError, match="no sweep.json"):
        claim_folder(out, manifest)


def test_bad_arguments_fail_before_the_first_cell(tmp_path) -> None:
    out = tmp_path / "sw"
    with pytest.raises(SimError, match="at least one policy"):
        run_sweep(_spec(), [0.0], 1, [""], out, progress=False)
    with pytest.raises(PredictorError):
        spec = RunSpec(SCENARIO, weights=str(tmp_path / "no_such_weights"), overrides=SHORT)
        run_sweep(spec, [0.0], 1, ["ungated"], out, progress=False)
    assert not (out / "cells").exists()


def test_cli_refuses_empty_policies_and_unreachable_ray(tmp_path, capsys) -> None:
    from sim.cli.app import main

    base = ["sweep", SCENARIO, "--predictor", "kinematic", "--out", str(tmp_path / "o")]
    t0 = time.monotonic()
    assert main([*base, "--policies", ""]) == 2
    assert main([*base, "--executor", "ray", "--address", "127.0.0.1:1"]) == 2
    assert time.monotonic() - t0 < 30.0
    err = capsys.readouterr().err.splitlines()
    assert "at least one policy" in err[0] and "no Ray cluster reachable" in err[1]


def test_unreachable_ray_address_fails_fast() -> None:
    t0 = time.monotonic()
    with pytest.raises(SimError, match="no Ray cluster reachable"):
        check_ray_address("127.0.0.1:1")
    with pytest.raises(SimError, match="expected HOST:PORT"):
        check_ray_address("nonsense")
    assert time.monotonic() - t0 < 30.0  # the bound; a refused port answers at once


def _workers(pid: int) -> list:
    """The sweep's episode workers: the children of its fork server."""
    import psutil

    def safe(fn, default):
        try:
            return fn()
        except psutil.Error:
            return default

    procs = psutil.Process(pid).children(recursive=True)
    servers = {p.pid for p in procs if "forkserver" in " ".join(safe(p.cmdline, []))}
    return [p for p in procs if safe(p.ppid, None) in servers]


def test_a_killed_worker_is_a_failed_cell_and_the_sweep_goes_on(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    scenario = tmp_path / "slow.toml"  # cells long enough to be killed mid-way
    scenario.write_text('backend = "sumo"\n[episode]\nwarmup_s = 5.0\nduration_s = 120.0\n')
    args = ["sweep", str(scenario), "--predictor", "kinematic", "--levels", "0", "--seeds", "2"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "sim", *args, "--policies", "ungated", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=ROOT,
    )
    t0 = time.monotonic()
    while not _workers(proc.pid):
        assert proc.poll() is None and time.monotonic() - t0 < 120, "no worker started"
        time.sleep(0.1)
    time.sleep(0.3)  # inside the episode (a 120 s episode runs for seconds on a quiet machine)
    try:
        victims = _workers(proc.pid)
        while not victims:  # between a worker's start-up and its cell, or a slow host
            assert proc.poll() is None and time.monotonic() - t0 < 120, "no worker to kill"
            time.sleep(0.05)
            victims = _workers(proc.pid)
        victims[0].send_signal(signal.SIGKILL)
    except BaseException:
        proc.kill()
        raise
    _out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-2000:]
    records = list(read_cells(out).values())
    assert len(records) == 2
    failed = [r for r in records if r["status"] != "ok"]
    assert len(failed) == 1 and failed[0]["error"] == WORKER_DIED
