"""A shared warm-up gives the same cells as an own one: the ground truth of every step, for
two policies, at levels 0 and 1; a sweep with and without it writes the same metrics."""

from __future__ import annotations

import csv
import json
import os
import signal

import numpy as np
import pytest

from detectors.calibration import Calibration
from detectors.detector import FailureDetector
from sim.errors import SimError
from sim.experiments import cell_group
from sim.experiments.cell_group import run_group, warmed_world
from sim.experiments.episode_pool import episode_pool
from sim.experiments.forked import run_forked
from sim.experiments.spec import RunSpec
from sim.experiments.sweep import run_sweep
from sim.experiments.sweep_cells import Cell
from sim.loop.closed_loop import run_episode
from sim.types import Snapshot
from tests.fakes.sim import ConstantVelocityPredictor, short

PRED = "tests.fakes.sim:ConstantVelocityPredictor"
POLICIES = ("ungated", "gated:TE")


def _digest(snap: Snapshot) -> tuple:
    order = np.argsort(snap.ids)
    return (round(snap.t_s, 6), snap.ids[order].tobytes(), snap.xy[order].tobytes(),
            snap.speed[order].tobytes(), snap.signal_state.tobytes())  # fmt: skip


class _Truths:
    """A StepSink keeping every step's ground-truth digest."""

    def __init__(self) -> None:
        self.steps: list[tuple] = []

    def begin(self, road_map, dt_s) -> None:
        pass

    def step(self, truth: Snapshot, observed: Snapshot) -> None:
        self.steps.append(_digest(truth))


def _truths(scenario, seed: int, policy: str, world=None) -> list[tuple]:
    cal = Calibration(thresholds={"TE": 0.9}, rate=0.05, num_samples=0)
    sink = _Truths()
    pred = ConstantVelocityPredictor()
    run_episode(scenario, seed, policy, pred, FailureDetector(), cal, sink=sink, world=world)
    return sink.steps


# each of these runs in a fresh pool process, as a sweep's cells do
def _shared(scenario, seed: int) -> dict[str, list[tuple]]:
    world = warmed_world(scenario, seed)
    got: dict[str, list[tuple]] = {}
    try:
        run_forked(
            list(POLICIES),
            lambda p: _truths(scenario, seed, p, world),
            lambda p, steps, died: got.__setitem__(p, steps if died is None else died),
        )
    finally:
        world.close()
    return got


def _own(scenario, seed: int, policy: str) -> list[tuple]:
    world = warmed_world(scenario, seed)
    try:
        return _truths(scenario, seed, policy, world)
    finally:
        world.close()


def _cold(scenario, seed: int, policy: str) -> list[tuple]:
    return _truths(scenario, seed, policy)  # the loop makes and resets the world itself


@pytest.mark.parametrize("level", [0.0, 1.0])
def test_shared_warm_up_gives_the_traffic_of_an_own_one(level: float) -> None:
    scenario = short(level, duration_s=8.0)
    seed = 2
    with episode_pool(2) as pool:
        shared = pool.submit(_shared, scenario, seed)
        own = {p: pool.submit(_own, scenario, seed, p) for p in POLICIES}
        cold = {p: pool.submit(_cold, scenario, seed, p) for p in POLICIES}
        shared = shared.result()
        own = {p: f.result() for p, f in own.items()}
        cold = {p: f.result() for p, f in cold.items()}
    a, b = (shared[p] for p in POLICIES)
    assert len(a) > 60 and len(b) > 60
    # until the ego first acts (its first command moves it in the step after the first) the
    # two policies see the same traffic; then the egos differ, and so do their steps
    assert a[0] == b[0] and a != b
    for p in POLICIES:
        assert shared[p] == own[p]  # every step of the episode, the ego's reactions included
        assert cold[p][0] == shared[p][0]  # a start without warm_up: the same first step
        if level == 0.0:
            assert cold[p] == shared[p]  # no address-dependent draws at level 0


def test_a_sweep_with_a_shared_warm_up_writes_the_same_cells(tmp_path) -> None:
    cal = tmp_path / "cal"
    cal.mkdir()
    Calibration(thresholds={"TE": 0.9}, rate=0.05, num_samples=0).save(cal)
    spec = RunSpec("sumo_cross", predictor=PRED, calibration=str(cal),
                   overrides={"warmup_s": 10.0, "duration_s": 6.0})  # fmt: skip
    policies = ["ungated", "gated:TE", "random:auto"]
    runs = {}
    for share in (False, True):
        out = tmp_path / f"share{int(share)}"
        records = run_sweep(spec, [1.0], [0], policies, out, workers=2, progress=False,
                            share_warmup=share)  # fmt: skip
        assert len(records) == 3 and all(r["status"] == "ok" for r in records), records
        # random:auto runs later, alone in its group: it warms up itself
        want = {p: "shared" if share and p != "random:auto" else "own" for p in policies}
        assert {r["policy"]: r["warmup"] for r in records} == want
        runs[share] = {r["policy"]: r for r in records}
        rows = list(csv.DictReader((out / "cells.csv").open()))
        assert {r["policy"]: r["warmup"] for r in rows} == want
        assert {r["ended"] for r in rows} <= {"horizon", "ego_left"}
    for p in policies:
        a, b = runs[False][p], runs[True][p]
        assert a["resolved_policy"] == b["resolved_policy"]
        assert json.dumps(a["metrics"], sort_keys=True) == json.dumps(b["metrics"], sort_keys=True)
    # the shared cells of the first pass ran in two processes forked from one warm-up
    first = [runs[True][p] for p in policies[:2]]
    assert len({r["pid"] for r in first}) == 2
    assert len({r["timings"]["warmup"] for r in first}) == 1


def test_a_forked_episode_that_dies_is_a_failed_cell(monkeypatch) -> None:
    real = cell_group.cell_record

    def dies_for_fallback(spec, scenario, world, cell, name, *rest):
        if name == "fallback":
            os.kill(os.getpid(), signal.SIGKILL)
        return real(spec, scenario, world, cell, name, *rest)

    monkeypatch.setattr(cell_group, "cell_record", dies_for_fallback)
    spec = RunSpec("sumo_cross", predictor=PRED, overrides={"warmup_s": 5.0, "duration_s": 1.0})
    jobs = [(Cell(0.0, 0, p), p) for p in ("ungated", "fallback", "oracle")]
    records = run_group(spec, jobs, share_warmup=True)
    assert [r["status"] for r in records] == ["ok", "error", "ok"]
    assert records[1]["error"] == cell_group.FORK_DIED + "killed by signal 9 (SIGKILL)"


def test_what_cannot_share_a_warm_up_is_refused(tmp_path) -> None:
    spec = RunSpec("sumo_cross", predictor=PRED, overrides={"warmup_s": 5.0, "duration_s": 1.0})
    with pytest.raises(SimError, match="executor local"):
        run_sweep(spec, [0.0], 1, ["ungated"], tmp_path / "a", executor="ray",
                  share_warmup=True, progress=False)  # fmt: skip
    highway = RunSpec("highway_intersection", predictor=PRED)
    with pytest.raises(SimError, match="needs a SUMO scenario"):
        run_sweep(highway, [0.0], 1, ["ungated"], tmp_path / "b", share_warmup=True,
                  progress=False)  # fmt: skip
    two_seeds = [(Cell(0.0, s, "ungated"), "ungated") for s in (0, 1)]
    with pytest.raises(SimError, match="one level and seed"):
        run_group(spec, two_seeds, share_warmup=True)
    two_policies = [(Cell(0.0, 0, p), p) for p in ("ungated", "oracle")]
    with pytest.raises(SimError, match="is one cell"):
        run_group(spec, two_policies)
