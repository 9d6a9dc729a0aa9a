"""Shift sweeps: every (level, seed, policy) cell of a scenario, in parallel, resumable.

- One JSON file per cell in ``OUT/cells/`` written as soon as the cell finishes (atomic
  rename), so an interrupted sweep resumes and skips finished cells; a cell that fails is
  recorded with its error (``status = "error"``) and the sweep goes on (re-run to retry).
- ``OUT/sweep.json`` says what the cells are computed from (the resolved scenario's SHA-256
  at each level, the predictor, the weights' and the calibration's SHA-256, the episode
  overrides, the code version); resuming into a folder of another sweep is refused, as is a
  folder with cells but no ``sweep.json`` (:mod:`sim.experiments.sweep_folder`). Cell keys
  are exact in the level. A cell file that cannot be read is run again, with a warning
  (:mod:`sim.experiments.sweep_cells`).
- A worker process that dies is recorded as a failed cell and the pool is restarted
  (:mod:`sim.experiments.sweep_executors`). Bad ``--weights``/``--calibration``, no policy, or
  a Ray address nobody listens on (checked within
  :data:`~sim.experiments.sweep_executors.RAY_CONNECT_TIMEOUT_S`) fail before any cell.
- The same seeds for every policy (paired comparison).
- ``random:auto`` runs after the other cells of its level: its rate is the mean gate
  fallback fraction of the first ``gated:`` or ``task:`` policy of the sweep at that level,
  from its finished cells; ``random:auto=POLICY`` matches the named one (:func:`auto_target`);
  ``random:spell`` (``=POLICY``) its mean spell too (:func:`resolve_twin`).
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
- Outputs (``sim.experiments.sweep_report``): ``cells.csv``, ``report.md`` with rates and 95 %
  CIs per level and policy, PNG plots of collision rate, TTC-breach rate, time to cross and gate
  activation vs shift level.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from sim.errors import SimError
from sim.experiments.cell_group import check_shareable
from sim.experiments.random_twin import auto_target, resolve_twin
from sim.experiments.spec import RunSpec, build_components, check_policy
from sim.experiments.sweep_cells import Cell, read_cells, write_cell
from sim.experiments.sweep_executors import check_ray_address, execute
from sim.experiments.sweep_folder import claim_folder, sweep_manifest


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

    Every cell runs in a fresh worker process (:mod:`sim.experiments.sweep_executors`), also
    with ``workers = 1``; with ``share_warmup`` the cells of one (level, seed) share one, each
    policy's episode in a fork of it after the warm-up (:mod:`sim.experiments.cell_group`).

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
        execute(spec, first, workers, executor, address, on_done, share_warmup, out)
        second = [
            (c, resolve_twin(c.policy, records, c.level, target))
            for c in todo
            if (target := auto_target(c.policy, policies)) is not None
        ]
        execute(spec, second, workers, executor, address, on_done, share_warmup, out)
    finally:
        if bar is not None:
            bar.close()
    final = list(read_cells(out).values())
    if report:
        from sim.experiments.sweep_report import write_report

        write_report(out, final, levels=[float(v) for v in levels], policies=policies)
    return final
