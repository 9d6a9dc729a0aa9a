"""The cells of one (level, seed): the world's warm-up, then each policy's episode after it.

Every sweep cell does its work in this order, with or without a shared warm-up:

1. resolve the scenario at the level, build the world and warm it up
   (:meth:`~sim.worlds.sumo.world.SumoWorld.warm_up`: SUMO's start and the traffic up to the
   step before the ego appears);
2. per policy: build the predictor, detector and calibration, take the provenance, run the
   episode on the warmed-up world (its ``reset`` goes on from the warm-up).

``share_warmup`` (SUMO scenarios, the ``local`` executor): step 1 runs once for all the
policies of the group, and each policy's episode runs in its own fork of the warmed-up
process (:mod:`sim.experiments.forked`; a group of one cell runs in this process and says
``warmup = "own"``), so all of them start from the same memory image,
the same as a cell that warmed up alone (tested in ``tests/sim/experiments/test_cell_group.py``).
Without it a group is one cell and both steps run in this process.

Why not SUMO's ``saveState``/``loadState``: measured on SUMO 1.28 with ``sumo_cross`` (seed 3,
state saved at ``t0 - dt`` with ``--save-state.rng``, ``--save-state.transportables`` and
``--save-state.precision 17``, loaded with ``simulation.loadState`` and with
``--load-state``) against the same episode run through: ``loadState`` drops the context
subscriptions; every walking pedestrian moved 0.7-0.9 m in the first step after the load
(7-10 m/s instead of 1.1-1.7 m/s) and person states are written with six significant
digits whatever the precision; vehicles matched for 11 steps at level 0 and then diverged, and
differed from the first step at level 1 (up to 5 mm). Without ``--save-state.transportables``
no pedestrian is restored, without ``--save-state.rng`` the insertions differ. A fork
restores everything.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from scenarios.spec import Backend, Scenario
from sim.errors import SimError
from sim.experiments.forked import fork_supported, run_forked
from sim.experiments.spec import RunSpec, build_components
from sim.experiments.sweep_cells import Cell, write_cell

if TYPE_CHECKING:
    from sim.worlds.base import World

FORK_DIED = "the episode's process (a fork of the warmed-up one) died: "


def check_shareable(scenario: Scenario, executor: str) -> None:
    """Raise SimError when the cells of ``scenario`` cannot share a warm-up with ``executor``:
    only SUMO worlds warm up, and only the ``local`` executor's single-threaded workers may
    fork (a Ray worker runs threads, which a fork does not carry)."""
    if scenario.backend is not Backend.SUMO:
        raise SimError(
            f"--share-warmup needs a SUMO scenario ({scenario.name} is {scenario.backend.value})"
        )
    if executor != "local":
        raise SimError(
            "--share-warmup needs --executor local (Ray workers run threads, which a fork "
            "does not carry)"
        )
    why = fork_supported()
    if why is not None:
        raise SimError(f"--share-warmup: {why}")


def _error_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"


def _base_record(
    cell: Cell, policy_name: str, warmup: str, spec: RunSpec, started_at: float | None = None
) -> dict:
    return {
        "level": cell.level,
        "seed": cell.seed,
        "policy": cell.policy,
        "resolved_policy": policy_name,
        "pid": os.getpid(),
        # wall clock (s since the epoch), the sweep's timeline: when the cell's own work began
        # (its warm-up included, a shared one not)
        "started_at": time.time() if started_at is None else started_at,
        "warmup": warmup,
        "end_after_cleared_s": spec.end_after_cleared_s,
    }


def cell_record(
    spec: RunSpec,
    scenario: Scenario,
    world: World,
    cell: Cell,
    policy_name: str,
    warmup: str,
    warmup_s: tuple[float, float],
    started_at: float | None = None,
    cpu_at_start: float | None = None,
) -> dict:
    """Run one cell's episode on ``world`` (warmed up for ``cell.seed``, or fresh) and return
    its JSON record; errors are recorded (``status = "error"``), not raised.

    Args:
        warmup_s: ``(wall, cpu)`` seconds of the start-up and warm-up the cell started from
            (``timings.warmup`` and ``timings.warmup_cpu``; a shared one in every cell of its
            group).
        started_at: when the cell's own work began (s since the epoch; default: now).
        cpu_at_start: this process' CPU time (``time.process_time``) then (default: now);
            ``timings.cpu`` is the CPU seconds of the cell's own work: its warm-up included
            when it had its own, not when it shared one (that ran once, in the group's process).
    """
    from sim.experiments.provenance import provenance
    from sim.gating.policies import needs_calibration
    from sim.loop.closed_loop import run_episode
    from sim.loop.config import LoopConfig

    cpu0 = time.process_time() if cpu_at_start is None else cpu_at_start
    record = _base_record(cell, policy_name, warmup, spec, started_at)
    try:
        parts = build_components(spec, need_calibration=needs_calibration(policy_name))
        prov = provenance(scenario, parts.predictor, parts.model_dir, parts.calibration_dir)
        record.update(inference=prov["inference"], provenance=prov)
        config = LoopConfig(
            predict_every=spec.predict_every, end_after_cleared_s=spec.end_after_cleared_s
        )
        res = run_episode(
            scenario,
            cell.seed,
            policy_name,
            parts.predictor,
            parts.detector,
            parts.calibration,
            config=config,
            world=world,
        )
        timings = {
            **res.timings_s,
            "warmup": round(warmup_s[0], 6),
            "warmup_cpu": round(warmup_s[1], 6),
            "cpu": round(time.process_time() - cpu0, 6),
        }
        record.update(status="ok", metrics=res.metrics, timings=timings, steps=res.steps)
        record["ego_start"] = res.ego_start  # where and when it appeared (may be shifted)
    except KeyboardInterrupt:
        raise
    except Exception as exc:
        record.update(status="error", error=_error_text(exc))
    record["finished_at"] = time.time()
    return record


def warmed_world(scenario: Scenario, seed: int) -> World:
    """The world of ``scenario``, warmed up for the episode ``seed`` where it can be."""
    from sim.seeding import world_seed
    from sim.worlds.base import make_world

    world = make_world(scenario)
    warm_up = getattr(world, "warm_up", None)
    if warm_up is not None:
        try:
            warm_up(world_seed(seed))
        except BaseException:
            world.close()
            raise
    return world


def run_group(
    spec: RunSpec,
    jobs: Sequence[tuple[Cell, str]],
    *,
    share_warmup: bool = False,
    out: Path | None = None,
) -> list[dict]:
    """Run the cells ``jobs`` (``(cell, resolved policy)`` of one level and seed) and return
    their records in order; ``out``: also write each cell's file as soon as it finishes (an
    interrupted sweep keeps it).

    Raises:
        SimError: cells of several levels or seeds, several cells without ``share_warmup``,
            or a group that cannot share (:func:`check_shareable`). A cell's failure, and a
            scenario or world that fails to start, are recorded in the records.
    """
    if not jobs:
        return []
    level, seed = jobs[0][0].level, jobs[0][0].seed
    if any((c.level, c.seed) != (level, seed) for c, _ in jobs):
        raise SimError("a cell group holds the cells of one level and seed")
    if len(jobs) > 1 and not share_warmup:
        raise SimError("without a shared warm-up a cell group is one cell")
    forking = share_warmup and len(jobs) > 1  # a group of one has nothing to share
    warmup = "shared" if forking else "own"
    records: list[dict] = []

    def keep(record: dict) -> None:
        records.append(record)
        if out is not None:
            write_cell(out, Cell(record["level"], record["seed"], record["policy"]), record)

    tic, cpu0, t_start = time.perf_counter(), time.process_time(), time.time()
    try:
        scenario = spec.scenario_at(level)
        if share_warmup:
            check_shareable(scenario, "local")
        world = warmed_world(scenario, seed)
    except Exception as exc:
        for cell, name in jobs:
            keep({**_base_record(cell, name, warmup, spec, t_start), "status": "error",
                  "error": _error_text(exc), "finished_at": time.time()})  # fmt: skip
        return records
    warm_s = (time.perf_counter() - tic, time.process_time() - cpu0)
    try:
        if not forking:
            cell, name = jobs[0]
            keep(cell_record(spec, scenario, world, cell, name, warmup, warm_s, t_start, cpu0))
            return records

        def run(job: tuple[Cell, str]) -> dict:
            return cell_record(spec, scenario, world, *job, warmup, warm_s)

        def on_result(job: tuple[Cell, str], record: dict | None, died: str | None) -> None:
            if record is None:
                cell, name = job
                now = time.time()
                record = {**_base_record(cell, name, warmup, spec), "status": "error",
                          "error": FORK_DIED + str(died), "started_at": now,
                          "finished_at": now}  # fmt: skip
            keep(record)

        try:
            run_forked(list(jobs), run, on_result)
        except Exception as exc:  # the forks could not start: the cells not run fail
            for cell, name in jobs[len(records) :]:
                keep({**_base_record(cell, name, warmup, spec), "status": "error",
                      "error": _error_text(exc), "finished_at": time.time()})  # fmt: skip
        return records
    finally:
        world.close()
