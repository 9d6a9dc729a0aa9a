"""Shift sweeps: every (level, seed, policy) cell of a scenario, in parallel, resumable.

- One JSON file per cell in ``OUT/cells/`` written as soon as the cell finishes (atomic
  rename), so an interrupted sweep resumes and skips finished cells; a cell that fails is
  recorded with its error (``status = "error"``) and the sweep goes on (re-run to retry).
- The same seeds for every policy (paired comparison).
- ``random:auto`` runs after the other cells of its level: its rate is the mean gate
  fallback fraction of the first ``gated:`` policy of the sweep at that level, from its
  finished cells.
- Executors: ``local`` = a process pool with a fresh process per cell
  (:mod:`sim.experiments.episode_pool`; one libsumo per process, the predictor loaded in each),
  ``ray`` =
  the same cells as Ray tasks (``ray.init(num_cpus=W)`` locally, ``address=`` for a cluster).
  Same seeds, same results.
- Outputs (``sim.experiments.sweep_report``): ``cells.csv``, ``report.md`` with rates and 95 % CIs
per
  level and policy, PNG plots of collision rate, TTC-breach rate, time to cross and gate
  activation vs shift level.
"""

from __future__ import annotations

import json
import math
import os
import re
import time
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import dataclass
from pathlib import Path

from sim.errors import SimError
from sim.experiments.episode_pool import THREAD_VARS, episode_pool
from sim.experiments.spec import RunSpec, build_components, check_policy

CELLS_DIR = "cells"


@dataclass(frozen=True)
class Cell:
    """One episode of the sweep."""

    level: float
    seed: int
    policy: str

    @property
    def key(self) -> str:
        safe = re.sub(r"[^A-Za-z0-9_.-]", "_", self.policy)
        return f"L{self.level:g}_s{self.seed}_{safe}"


def run_cell(spec: RunSpec, cell: Cell, policy_name: str) -> dict:
    """Run one cell; returns its JSON record (errors are recorded, not raised)."""
    from sim.experiments.provenance import provenance
    from sim.loop import LoopConfig, run_episode

    record = {
        "level": cell.level,
        "seed": cell.seed,
        "policy": cell.policy,
        "resolved_policy": policy_name,
        "pid": os.getpid(),
        "started_at": time.time(),  # wall clock (s since the epoch): the sweep's timeline
    }
    try:
        scenario = spec.scenario_at(cell.level)
        parts = build_components(spec, need_calibration=policy_name.startswith("gated:"))
        prov = provenance(scenario, parts.predictor, parts.model_dir, parts.calibration_dir)
        record.update(inference=prov["inference"], provenance=prov)
        res = run_episode(
            scenario,
            cell.seed,
            policy_name,
            parts.predictor,
            parts.detector,
            parts.calibration,
            config=LoopConfig(predict_every=spec.predict_every),
        )
        record.update(status="ok", metrics=res.metrics, timings=res.timings_s, steps=res.steps)
    except KeyboardInterrupt:
        raise
    except Exception as exc:
        record.update(status="error", error=f"{type(exc).__name__}: {' '.join(str(exc).split())}")
    record["finished_at"] = time.time()
    return record


# ---------------------------------------------------------------------------- storage
def jsonable(value):
    """NaN -> None, +-inf -> "inf"/"-inf", numpy scalars -> Python (for strict JSON)."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, str):
        value = value.item()
    if isinstance(value, float):
        if math.isnan(value):
            return None
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
    return value


def write_cell(out: Path, cell: Cell, record: dict) -> Path:
    path = out / CELLS_DIR / f"{cell.key}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(jsonable(record), indent=1, allow_nan=False))
    tmp.replace(path)
    return path


def read_cells(out: Path) -> dict[str, dict]:
    folder = out / CELLS_DIR
    if not folder.is_dir():
        return {}
    return {p.stem: json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))}


# ---------------------------------------------------------------------------- executors
def _local_run(spec: RunSpec, jobs: list[tuple[Cell, str]], workers: int, on_done) -> None:
    # every cell in a fresh process, also with one worker (sim/experiments/episode_pool.py says why)
    with episode_pool(workers) as pool:
        pending: dict[Future, Cell] = {pool.submit(run_cell, spec, c, n): c for c, n in jobs}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                on_done(pending.pop(fut), fut.result())


def _ray_run(spec, jobs, workers: int, address: str | None, on_done) -> None:
    import ray

    started = not ray.is_initialized()
    if started:
        if address:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(num_cpus=max(1, workers), include_dashboard=False, log_to_driver=False)
    env = {"env_vars": dict.fromkeys(THREAD_VARS, "1")}
    # max_calls=1: a fresh worker process per cell, as sim/experiments/episode_pool.py
    task = ray.remote(num_cpus=1, max_calls=1, runtime_env=env)(run_cell)
    refs = {task.remote(spec, c, n): c for c, n in jobs}
    try:
        while refs:
            done, _ = ray.wait(list(refs), num_returns=1)
            for ref in done:
                on_done(refs.pop(ref), ray.get(ref))
    except KeyboardInterrupt:
        for ref in refs:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()  # we started it: leave no Ray processes behind


def _execute(spec, jobs, workers, executor, address, on_done) -> None:
    if not jobs:
        return
    if executor == "local":
        _local_run(spec, jobs, workers, on_done)
    elif executor == "ray":
        _ray_run(spec, jobs, workers, address, on_done)
    else:
        raise SimError(f"unknown executor {executor!r}; use local or ray")


def auto_rate(records: Sequence[dict], level: float, gated: str) -> float:
    """Mean gate fallback fraction of ``gated`` at ``level`` over its finished cells."""
    fr = [
        r["metrics"]["gate_fallback_fraction"]
        for r in records
        if r.get("status") == "ok" and r["policy"] == gated and r["level"] == level
    ]
    return float(sum(fr) / len(fr)) if fr else 0.0


def run_sweep(
    spec: RunSpec,
    levels: Sequence[float],
    seeds: int | Sequence[int],
    policies: Sequence[str],
    out: str | Path,
    *,
    workers: int = 1,
    executor: str = "local",
    address: str | None = None,
    progress: bool = True,
    report: bool = True,
) -> list[dict]:
    """Run (or resume) the sweep of ``spec`` into ``out``; returns every cell record
    (finished ones too).

    Every cell runs in a fresh worker process (see ``_local_run``), also with ``workers = 1``.

    Raises:
        SimError: bad arguments (unknown policy or score, ``random:auto`` without a gated
            policy, unknown executor). Cell failures are recorded, not raised.
        KeyboardInterrupt: on Ctrl-C; the finished cells stay on disk.
    """
    out = Path(out)
    seed_list = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    policies = [p.strip() for p in policies if p.strip()]
    gated = [p for p in policies if p.startswith("gated:")]
    for p in policies:  # validate names up front (thresholds are checked in the cells)
        if p == "random:auto":
            if not gated:
                raise SimError("random:auto needs a gated:SCORE policy in the same sweep")
            continue
        check_policy(p)
    spec.scenario_at(float(levels[0]))  # a bad scenario fails here, once
    out.mkdir(parents=True, exist_ok=True)
    done = read_cells(out)
    records = [r for r in done.values() if r.get("status") == "ok"]
    cells = [Cell(float(lv), s, p) for lv in levels for s in seed_list for p in policies]
    todo = [c for c in cells if done.get(c.key, {}).get("status") != "ok"]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(cells), initial=len(cells) - len(todo), desc="sweep", unit="cell")

    def on_done(cell: Cell, record: dict) -> None:
        write_cell(out, cell, record)
        records.append(record)
        if bar is not None:
            bar.update(1)
            if record.get("status") != "ok":
                bar.write(f"cell {cell.key} failed: {record.get('error')}")

    try:
        # Longest first: shifted cells run longer (the ego waits and stops more; at the
        # preset's shift 1 every episode runs to its time limit), so they start first and
        # the short ones fill the sweep's end instead of one worker finishing alone.
        todo = sorted(todo, key=lambda c: -c.level)
        first = [(c, c.policy) for c in todo if c.policy != "random:auto"]
        _execute(spec, first, workers, executor, address, on_done)
        second = [
            (c, f"random:{auto_rate(records, c.level, gated[0]):.6f}")
            for c in todo
            if c.policy == "random:auto"
        ]
        _execute(spec, second, workers, executor, address, on_done)
    finally:
        if bar is not None:
            bar.close()
    final = list(read_cells(out).values())
    if report:
        from sim.experiments.sweep_report import write_report

        write_report(out, final, levels=[float(v) for v in levels], policies=policies)
    return final
