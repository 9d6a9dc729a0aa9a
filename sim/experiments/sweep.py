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
from dataclasses import dataclass, field
from pathlib import Path

from sim.errors import SimError
from sim.experiments.episode_pool import THREAD_VARS, episode_pool, one_thread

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


@dataclass(frozen=True)
class SweepSpec:
    """Everything a worker needs to run a cell (picklable)."""

    scenario: str
    shift_axes: tuple[str, ...] | None = None
    predictor: str = "grip"  # "grip" (from weights), "kinematic", or "module:attr"
    weights: str | None = None
    calibration: str | None = None  # a directory with calibration.json (default: weights)
    predict_every: int = 1
    overrides: dict = field(default_factory=dict)  # episode section overrides (tests, demo)


# ---------------------------------------------------------------------------- components
_CACHE: dict[tuple, tuple] = {}


def _resolve_model_dir(weights: str | None) -> Path:
    from predictors.checkpoint import default_weights_dir

    root = Path(weights) if weights else default_weights_dir()
    if not (root / "config.json").is_file() and (root / "ensemble").is_dir():
        return root / "ensemble"
    return root


def load_components(spec: SweepSpec, need_calibration: bool) -> tuple:
    """``(predictor, detector, calibration)`` for ``spec``, cached per process.

    Loading the ``grip`` predictor also puts torch on one thread for this process: the loop
    predicts one small scene per step, where intra-op threads only add synchronisation (on a
    busy 2-core machine a step took ~160 ms with torch's default threads, ~3 ms with one).
    """
    key = (spec.predictor, spec.weights, spec.calibration, need_calibration)
    if key in _CACHE:
        return _CACHE[key]
    from detectors.calibration import load_calibration
    from detectors.detector import FailureDetector

    if spec.predictor == "grip":
        from predictors.checkpoint import load_predictor

        one_thread()

        model_dir = _resolve_model_dir(spec.weights)
        predictor = load_predictor(model_dir)
        # `predguard calibrate --weights ROOT` writes ROOT/calibration.json next to ROOT/ensemble
        root = Path(spec.weights) if spec.weights else model_dir.parent
        default_cal = root if (root / "calibration.json").is_file() else model_dir
        cal_dir = Path(spec.calibration) if spec.calibration else default_cal
    elif spec.predictor == "kinematic":
        from predictors.baselines.kinematic import KinematicPredictor

        predictor, cal_dir = KinematicPredictor(), Path(spec.calibration or "")
    elif ":" in spec.predictor:
        import importlib
        import sys

        mod, _, attr = spec.predictor.partition(":")
        if os.getcwd() not in sys.path:
            sys.path.append(os.getcwd())  # like `python -m`: modules of the working directory
        try:
            predictor = getattr(importlib.import_module(mod), attr)()
        except (ImportError, AttributeError) as exc:
            raise SimError(f"cannot load predictor {spec.predictor!r}: {exc}") from None
        cal_dir = Path(spec.calibration or "")
    else:
        raise SimError(f"unknown predictor {spec.predictor!r}; use grip, kinematic or module:attr")
    calibration = None
    if need_calibration and spec.predictor != "grip" and not spec.calibration:
        raise SimError(f"gated policies with predictor {spec.predictor!r} need --calibration DIR")
    if need_calibration or spec.calibration:
        calibration = load_calibration(cal_dir, check_hash=spec.predictor == "grip")
    _CACHE[key] = (predictor, FailureDetector(), calibration)
    return _CACHE[key]


def load_cell_scenario(spec: SweepSpec, level: float):
    from scenarios.loader import load_scenario

    scenario = load_scenario(spec.scenario, shift_level=level, shift_axes=spec.shift_axes)
    if spec.overrides:
        episode = scenario.episode.model_copy(update=spec.overrides)
        scenario = scenario.model_copy(update={"episode": episode})
    return scenario


def run_cell(spec: SweepSpec, cell: Cell, policy_name: str) -> dict:
    """Run one cell; returns its JSON record (errors are recorded, not raised)."""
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
        scenario = load_cell_scenario(spec, cell.level)
        predictor, detector, calibration = load_components(spec, policy_name.startswith("gated:"))
        res = run_episode(
            scenario,
            cell.seed,
            policy_name,
            predictor,
            detector,
            calibration,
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
def _local_run(spec: SweepSpec, jobs: list[tuple[Cell, str]], workers: int, on_done) -> None:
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


def check_policy(name: str) -> None:
    """Raise SimError for an unknown policy or score (thresholds are checked later)."""
    from detectors.scores import score_names
    from sim.gating.policies import make_policy

    th = {name[6:]: 0.0} if name.startswith("gated:") else None
    make_policy(name, thresholds=th, score_names=score_names(), dt_s=0.1)


def run_sweep(
    scenario: str | Path,
    levels: Sequence[float],
    seeds: int | Sequence[int],
    policies: Sequence[str],
    out: str | Path,
    *,
    shift_axes: tuple[str, ...] | None = None,
    workers: int = 1,
    executor: str = "local",
    address: str | None = None,
    predictor: str = "grip",
    weights: str | Path | None = None,
    calibration: str | Path | None = None,
    predict_every: int = 1,
    overrides: dict | None = None,
    progress: bool = True,
    report: bool = True,
) -> list[dict]:
    """Run (or resume) a sweep into ``out``; returns every cell record (finished ones too).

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
    spec = SweepSpec(
        str(scenario),
        shift_axes,
        predictor,
        None if weights is None else str(weights),
        None if calibration is None else str(calibration),
        predict_every,
        dict(overrides or {}),
    )
    load_cell_scenario(spec, float(levels[0]))  # a bad scenario fails here, once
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
