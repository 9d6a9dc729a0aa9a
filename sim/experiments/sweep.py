"""Shift sweeps: every (level, seed, policy) cell of a scenario, in parallel, resumable.

- One JSON file per cell in ``OUT/cells/`` written as soon as the cell finishes (atomic
  rename), so an interrupted sweep resumes and skips finished cells; a cell that fails is
  recorded with its error (``status = "error"``) and the sweep goes on (re-run to retry).
- ``OUT/sweep.json`` says what the cells are computed from (the resolved scenario's SHA-256
  at each level, the predictor, the weights' and the calibration's SHA-256, the episode
  overrides, the code version); resuming into a folder of another sweep is refused, as is a
  folder with cells but no ``sweep.json``. Cell keys are exact in the level. A cell file
  that cannot be read is run again, with a warning.
- A worker process that dies is recorded as a failed cell and the pool is restarted
  (:func:`_local_run`). Bad ``--weights``/``--calibration``, no policy, or a Ray address
  nobody listens on (checked within :data:`RAY_CONNECT_TIMEOUT_S`) fail before any cell.
- The same seeds for every policy (paired comparison).
- ``random:auto`` runs after the other cells of its level: its rate is the mean gate
  fallback fraction of the first ``gated:`` or ``task:`` policy of the sweep at that level,
  from its finished cells; ``random:auto=POLICY`` matches the named one (:func:`auto_target`).
- Executors: ``local`` = a process pool with a fresh process per cell
  (:mod:`sim.experiments.episode_pool`; one libsumo per process, the predictor loaded in each),
  ``ray`` =
  the same cells as Ray tasks (``ray.init(num_cpus=W)`` locally, ``address=`` for a cluster).
  Same seeds, same results.
- ``share_warmup`` (``--share-warmup``, local executor, SUMO): the cells of one (level, seed)
  run as one task that warms the world up once and runs each policy's episode in a fork of
  the warmed-up process (:mod:`sim.experiments.cell_group`); the cells are the same as
  without it. ``random:auto`` cells form their own group in the second pass.
- ``spec.end_after_cleared_s`` (``--end-after-cleared-s``): episodes end that long after the
  ego cleared the junction; each cell's ``ended`` metric says how it ended, and the margin is
  part of the sweep's identity (a folder holds cells of one margin).
- Outputs (``sim.experiments.sweep_report``): ``cells.csv``, ``report.md`` with rates and 95 % CIs
per
  level and policy, PNG plots of collision rate, TTC-breach rate, time to cross and gate
  activation vs shift level.
"""

from __future__ import annotations

import json
import math
import re
import socket
import sys
import time
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

from sim.errors import SimError
from sim.experiments.cell_group import check_shareable, run_group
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
        """The cell's file name: exact in the level (``0.5`` as ``L0.5``; a level ``%g``
        would round, such as 0.1234561, by its full ``repr``), so no two cells share one."""
        safe = re.sub(r"[^A-Za-z0-9_.-]", "_", self.policy)
        return f"L{level_text(self.level)}_s{self.seed}_{safe}"


def level_text(level: float) -> str:
    """``level`` as short text that reads back as exactly the same float."""
    short = f"{level:g}"
    return short if float(short) == level else repr(float(level))


def run_cell(spec: RunSpec, cell: Cell, policy_name: str) -> dict:
    """Run one cell with its own warm-up; returns its JSON record (errors are recorded, not
    raised). :func:`sim.experiments.cell_group.run_group` says what a cell does."""
    return run_group(spec, [(cell, policy_name)])[0]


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


def read_cells(out: Path, unreadable: list[Path] | None = None) -> dict[str, dict]:
    """Cell key -> record of every cell file in ``out``; a file that is not a JSON object
    (a torn write, a disk fault) is skipped and appended to ``unreadable``."""
    folder = out / CELLS_DIR
    if not folder.is_dir():
        return {}
    cells: dict[str, dict] = {}
    for path in sorted(folder.glob("*.json")):
        try:
            record = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, ValueError, RecursionError):
            record = None
        if isinstance(record, dict):
            cells[path.stem] = record
        elif unreadable is not None:
            unreadable.append(path)
    return cells


# ---------------------------------------------------------------------------- executors
WORKER_DIED = (
    "the worker process died (killed by a signal: the OOM killer, SIGKILL, or a crash "
    "inside the simulator)"
)


Group = list[tuple[Cell, str]]
"""Cells run by one task: one cell, or with a shared warm-up the cells of one level and seed."""


def _local_run(
    spec: RunSpec, groups: list[Group], workers: int, on_done, share: bool, out: Path
) -> None:
    """Run ``groups`` on fresh processes (sim/experiments/episode_pool.py says why), at most
    ``workers`` at a time, surviving dead workers.

    A worker that dies (SIGKILL, the OOM killer) breaks the whole pool. With one group in
    flight its cells not yet on disk are recorded as failed with :data:`WORKER_DIED` and the
    others go on in a new pool. With several in flight every one of them fails alike, so they
    run again one at a time, where a death names its group (a group killed once by an outside
    hand then succeeds on its second run). (A shared warm-up's forked episode that dies is
    recorded by its group, which goes on.)
    """
    queue = list(groups)
    suspects: list[Group] = []
    while queue or suspects:
        if suspects:
            batch, width = [suspects.pop(0)], 1
        else:
            batch, width, queue = queue, workers, []
        in_flight, not_started = _pool_pass(spec, batch, width, on_done, share, out)
        if len(in_flight) == 1:  # the only group running: it is the one that died
            finished = read_cells(out)
            for cell, name in in_flight[0]:
                if finished.get(cell.key, {}).get("status") != "ok":
                    on_done(cell, _died_record(cell, name))
        else:
            suspects.extend(g for g in (_unfinished(g, out) for g in in_flight) if g)
        queue = not_started + queue


def _unfinished(group: Group, out: Path) -> Group:
    """The cells of ``group`` without a finished cell file (a group's worker writes each)."""
    finished = read_cells(out)
    return [(c, n) for c, n in group if finished.get(c.key, {}).get("status") != "ok"]


def _pool_pass(spec, groups, width: int, on_done, share: bool, out: Path) -> tuple[list, list]:
    """Run ``groups`` with at most ``width`` in flight until done or the pool breaks; returns
    ``(in flight when it broke, not started)`` (both empty when every group finished)."""
    pending = list(reversed(groups))
    with episode_pool(width) as pool:
        running: dict[Future, Group] = {}
        while pending or running:
            while pending and len(running) < width:
                group = pending.pop()
                # a shared group writes each cell as it finishes (an interrupted group
                # keeps them); a single cell comes back to on_done at once
                fut = pool.submit(run_group, spec, group, share_warmup=share,
                                  out=out if share else None)  # fmt: skip
                running[fut] = group
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in done:
                group = running.pop(fut)
                try:
                    records = fut.result()
                except BrokenProcessPool:
                    return [group, *running.values()], list(reversed(pending))
                for (cell, _), record in zip(group, records, strict=True):
                    on_done(cell, record)
    return [], []


def _died_record(cell: Cell, policy_name: str) -> dict:
    now = time.time()
    return {
        "level": cell.level,
        "seed": cell.seed,
        "policy": cell.policy,
        "resolved_policy": policy_name,
        "status": "error",
        "error": WORKER_DIED,
        "started_at": now,
        "finished_at": now,
    }


def _ray_run(spec, jobs: list[tuple[Cell, str]], workers: int, address, on_done) -> None:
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


def _execute(spec, jobs, workers, executor, address, on_done, share: bool, out: Path) -> None:
    if not jobs:
        return
    if executor == "local":
        _local_run(spec, group_cells(jobs, share), workers, on_done, share, out)
    elif executor == "ray":
        _ray_run(spec, jobs, workers, address, on_done)
    else:
        raise SimError(f"unknown executor {executor!r}; use local or ray")


def group_cells(jobs: Sequence[tuple[Cell, str]], share: bool) -> list[Group]:
    """One group per cell, or with ``share`` one per (level, seed), in the order of their
    first cells."""
    if not share:
        return [[job] for job in jobs]
    groups: dict[tuple[float, int], Group] = {}
    for cell, name in jobs:
        groups.setdefault((cell.level, cell.seed), []).append((cell, name))
    return list(groups.values())


AUTO = "random:auto"


def auto_target(policy: str, policies: Sequence[str]) -> str | None:
    """The gate policy whose fallback rate ``policy`` matches: ``random:auto`` the first
    ``gated:``/``task:`` policy of ``policies``, ``random:auto=POLICY`` that one; ``None``
    for other policies.

    Raises:
        SimError: ``random:auto`` without a gate policy, or ``=POLICY`` naming no gate policy
            of ``policies``.
    """
    from sim.gating.policies import needs_calibration

    if policy != AUTO and not policy.startswith(AUTO + "="):
        return None
    gates = [p for p in policies if needs_calibration(p)]
    name = policy[len(AUTO) + 1 :] if policy != AUTO else (gates[0] if gates else "")
    if name not in gates:
        raise SimError(
            f"{policy} needs its gate policy (gated:SCORE or task:SCORE) in the same sweep"
        )
    return name


def auto_rate(records: Sequence[dict], level: float, gated: str) -> float:
    """Mean gate fallback fraction of ``gated`` at ``level`` over its finished cells."""
    fr = [
        r["metrics"]["gate_fallback_fraction"]
        for r in records
        if r.get("status") == "ok" and r["policy"] == gated and r["level"] == level
    ]
    return float(sum(fr) / len(fr)) if fr else 0.0


class SweepFolderMismatch(SimError):
    """``--out`` holds cells of another sweep (or of unknown origin): refused, not reused."""


SWEEP_MANIFEST = "sweep.json"
RAY_CONNECT_TIMEOUT_S = 10.0
IDENTITY = (
    "scenario",
    "shift_axes",
    "predictor",
    "predict_every",
    "overrides",
    "weights_sha256",
    "calibration_sha256",
    "code",
    "end_after_cleared_s",
)
"""What a sweep folder is for: a resume must match on every one (levels, seeds and policies
may differ: cells are keyed by them)."""


def sweep_manifest(spec: RunSpec, levels: Sequence[float], parts) -> dict:
    """What the cells of this sweep are computed from: the spec, the SHA-256 of the resolved
    scenario at each level, of the weights and of the calibration, and the code version."""
    from sim.experiments.provenance import (
        file_sha256,
        git_state,
        scenario_sha256,
        software_versions,
        weights_sha256,
    )

    cal = (
        None if parts.calibration_dir is None else Path(parts.calibration_dir) / "calibration.json"
    )
    return {
        "scenario": spec.scenario,
        "shift_axes": None if spec.shift_axes is None else list(spec.shift_axes),
        "predictor": spec.predictor,
        "predict_every": spec.predict_every,
        "overrides": dict(spec.overrides),
        "end_after_cleared_s": spec.end_after_cleared_s,
        "weights_sha256": weights_sha256(parts.model_dir),
        "calibration_sha256": file_sha256(cal) if cal is not None and cal.is_file() else None,
        "code": {"predguard": software_versions()["predguard"], "git_commit": git_state()[0]},
        "scenario_sha256": {
            level_text(float(lv)): scenario_sha256(spec.scenario_at(float(lv))) for lv in levels
        },
    }


def _short(value: object) -> str:
    text = json.dumps(value, sort_keys=True)
    return text if len(text) <= 60 else text[:57] + "..."


def claim_folder(out: Path, manifest: dict) -> None:
    """Write ``out/sweep.json``, or check that the sweep already in ``out`` is this one.

    Raises:
        SweepFolderMismatch: the folder holds cells of a sweep with another scenario (at a shared
            level), predictor, weights, calibration, episode overrides or code version, or
            cells without a ``sweep.json`` (their origin is unknown).
    """
    path = out / SWEEP_MANIFEST
    has_cells = (out / CELLS_DIR).is_dir() and any((out / CELLS_DIR).glob("*.json"))
    if path.is_file():
        try:
            old = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, ValueError):
            old = None
        if not isinstance(old, dict):
            raise SweepFolderMismatch(
                f"{path} is unreadable; cannot tell what its cells are (use a new --out)"
            )
        for key in IDENTITY:
            if old.get(key) != manifest[key]:
                raise SweepFolderMismatch(
                    f"{out} holds a sweep with another {key} ({_short(old.get(key))}, now "
                    f"{_short(manifest[key])}); use a new --out to keep both"
                )
        old_levels = (
            old.get("scenario_sha256") if isinstance(old.get("scenario_sha256"), dict) else {}
        )
        for level, sha in manifest["scenario_sha256"].items():
            if level in old_levels and old_levels[level] != sha:
                raise SweepFolderMismatch(
                    f"{out} holds a sweep of another resolved scenario at level {level} "
                    "(its SHA-256 differs); use a new --out to keep both"
                )
        manifest = {**manifest, "scenario_sha256": {**old_levels, **manifest["scenario_sha256"]}}
    elif has_cells:
        raise SweepFolderMismatch(
            f"{out} holds cells but no {SWEEP_MANIFEST} (an older predguard's sweep?), so "
            "what they were computed from is unknown; use a new --out"
        )
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(jsonable(manifest), indent=1, sort_keys=True))
    tmp.replace(path)


def check_ray_address(address: str | None) -> None:
    """Refuse, within :data:`RAY_CONNECT_TIMEOUT_S`, a Ray address nobody listens on (``ray.init``
    would retry for minutes). ``None``, ``auto`` and ``local`` are left to Ray."""
    if not address or address in ("auto", "local"):
        return
    target = address.removeprefix("ray://")
    host, _, port = target.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise SimError(f"--address {address!r}: expected HOST:PORT or ray://HOST:PORT")
    try:
        socket.create_connection(
            (host.strip("[]"), int(port)), timeout=RAY_CONNECT_TIMEOUT_S
        ).close()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise SimError(
            f"--address {address}: no Ray cluster reachable within {RAY_CONNECT_TIMEOUT_S:g} s "
            f"({reason})"
        ) from None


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
    share_warmup: bool = False,
) -> list[dict]:
    """Run (or resume) the sweep of ``spec`` into ``out``; returns every cell record
    (finished ones too).

    Every cell runs in a fresh worker process (see ``_local_run``), also with ``workers = 1``;
    with ``share_warmup`` the cells of one (level, seed) share one, each policy's episode in
    a fork of it after the warm-up (:mod:`sim.experiments.cell_group`).

    Raises:
        SimError: bad arguments (no policy, unknown policy or score, ``random:auto`` without
            a gated policy, unknown executor, an unreachable Ray address, ``share_warmup``
            where it cannot run: :func:`~sim.experiments.cell_group.check_shareable`), a
            folder holding another sweep (:func:`claim_folder`). Cell failures are recorded,
            not raised.
        PredictorError, DetectorError: unreadable weights or calibration, before any cell.
        KeyboardInterrupt: on Ctrl-C; the finished cells stay on disk.
    """
    out = Path(out)
    seed_list = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    policies = [p.strip() for p in policies if p.strip()]
    if not policies or not seed_list or not levels:
        raise SimError("a sweep needs at least one policy, one seed and one level")
    from sim.gating.policies import needs_calibration

    gated = [p for p in policies if needs_calibration(p)]
    for p in policies:  # validate names up front (thresholds are checked in the cells)
        if auto_target(p, policies) is None:
            check_policy(p)
    if executor == "ray":
        check_ray_address(address)
    elif executor != "local":
        raise SimError(f"unknown executor {executor!r}; use local or ray")
    first_scenario = spec.scenario_at(float(levels[0]))  # a bad scenario fails here, once
    if share_warmup:
        check_shareable(first_scenario, executor)
    # a bad --weights or --calibration fails here, before any cell (not in every cell)
    parts = build_components(spec, need_calibration=bool(gated))
    out.mkdir(parents=True, exist_ok=True)
    claim_folder(out, sweep_manifest(spec, levels, parts))
    unreadable: list[Path] = []
    done = read_cells(out, unreadable)
    for path in unreadable:
        print(f"predguard: warning: {path} is unreadable; running that cell again", file=sys.stderr)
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
        first = [(c, c.policy) for c in todo if auto_target(c.policy, policies) is None]
        _execute(spec, first, workers, executor, address, on_done, share_warmup, out)
        second = [
            (c, f"random:{auto_rate(records, c.level, target):.6f}")
            for c in todo
            if (target := auto_target(c.policy, policies)) is not None
        ]
        _execute(spec, second, workers, executor, address, on_done, share_warmup, out)
    finally:
        if bar is not None:
            bar.close()
    final = list(read_cells(out).values())
    if report:
        from sim.experiments.sweep_report import write_report

        write_report(out, final, levels=[float(v) for v in levels], policies=policies)
    return final
