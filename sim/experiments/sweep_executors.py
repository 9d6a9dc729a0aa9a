"""Running a sweep's cells: the local process pool that survives dead workers, or Ray.

Every cell runs in a fresh worker process (:mod:`sim.experiments.episode_pool` says why); with
a shared warm-up the cells of one (level, seed) form one group run by one task
(:mod:`sim.experiments.cell_group`). A worker that dies is recorded as a failed cell
(:data:`WORKER_DIED`) and the pool is restarted (:func:`_local_run`). A Ray address nobody
listens on is refused within :data:`RAY_CONNECT_TIMEOUT_S` (:func:`check_ray_address`).
"""

from __future__ import annotations

import socket
import time
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from sim.errors import SimError
from sim.experiments.cell_group import run_group
from sim.experiments.episode_pool import THREAD_VARS, episode_pool
from sim.experiments.spec import RunSpec
from sim.experiments.sweep_cells import Cell, read_cells

RAY_CONNECT_TIMEOUT_S = 10.0


def run_cell(spec: RunSpec, cell: Cell, policy_name: str) -> dict:
    """Run one cell with its own warm-up; returns its JSON record (errors are recorded, not
    raised). :func:`sim.experiments.cell_group.run_group` says what a cell does."""
    return run_group(spec, [(cell, policy_name)])[0]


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


def execute(spec, jobs, workers, executor, address, on_done, share: bool, out: Path) -> None:
    """Run ``jobs`` (``(cell, resolved policy)``) with ``executor`` (``local`` or ``ray``),
    ``on_done(cell, record)`` for each finished cell; SimError for another executor."""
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
