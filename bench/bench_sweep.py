"""Sweep throughput on ``sumo_cross``: cells per hour with and without the shared warm-up and
the early end, with 1 and 2 workers, all in the same run.

The sweep: level 0 (where the ego crosses, so the early end can cut episodes short), seeds
0-1, seven policies (``ungated``, ``gated:TE``, ``gated:MI``, ``gated:FPE_z``, ``fallback``,
``oracle``, ``random:auto``: 14 cells) with the shipped GRIP ensemble and calibration (the
kinematic baseline with a fixed TE threshold where the weights are missing), the preset's own
episodes (60 s warm-up, up to 120 s). Four variants per worker count, run alternately so the
host's drift spreads over all of them:

- ``own``: every cell warms its world up itself (the default);
- ``shared``: ``--share-warmup``, one warm-up per (level, seed), each policy's episode in a
  fork of it (``random:auto``, run after the others, warms up again);
- ``own_early`` / ``shared_early``: the same with ``--end-after-cleared-s`` :data:`MARGIN_S`.

Per variant: ``cells_per_hour`` end to end (the sweep's start-up, both passes and the
report included), ``cells_per_hour_workers_up`` from the first warm-up's start to the last
cell's end (what a long sweep sees), ``speedup`` and ``speedup_workers_up`` against ``own``
at the same worker count, the mean seconds of a cell's episode loop in its worker
(``cell_s_in_worker``, ``timings.total``) and of its warm-up (``warmup_s``, a shared one
counted once per cell), and whether every cell's metrics equal the ``own`` run's
(``same_cells_as_own``, the early ones against ``own_early``). ``load_avg`` is the 1-minute
load before each run: 2 workers need 2 free cores.

Wall-clock rates on this shared host swing with the other work on it (cells of the same
variant took 8-31 s at load averages of 5-18 in one run), so each variant's cost is also
measured in CPU seconds per cell, which waiting for a core does not inflate: the cell
process' CPU time (``timings.cpu``) plus, for a shared warm-up, its group's warm-up CPU time
divided over the group's cells. ``cpu_s_per_cell``, ``cpu_speedup`` (own's cost over the
variant's, same worker count) and ``cells_per_hour_2_free_cores`` = 2 x 3600 s / that cost
(two workers on two free cores, the sweep's own start-up left out).

Quick mode: 1 seed, 3 policies, a 10 s warm-up and 20 s episodes, 1 and 2 workers.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

SCENARIO = "scenarios/presets/sumo_cross.toml"
MARGIN_S = 5.0
POLICIES = ("ungated", "gated:TE", "gated:MI", "gated:FPE_z", "fallback", "oracle", "random:auto")
QUICK_POLICIES = ("ungated", "gated:TE", "random:auto")
VARIANTS = {  # name: (share_warmup, end_after_cleared_s)
    "own": (False, None),
    "shared": (True, None),
    "own_early": (False, MARGIN_S),
    "shared_early": (True, MARGIN_S),
}


def _spec(quick: bool, margin: float | None):
    """The sweep's RunSpec: GRIP with its calibration, else the kinematic baseline with a
    fixed TE threshold (then only ``gated:TE`` of the gated policies can run)."""
    from sim.experiments.spec import RunSpec, build_components

    over = {"warmup_s": 10.0, "duration_s": 20.0} if quick else {}
    spec = RunSpec(SCENARIO, predictor="grip", overrides=over, end_after_cleared_s=margin)
    try:
        build_components(spec, need_calibration=True)
        return spec, "grip"
    except Exception:
        from detectors.calibration import Calibration

        cal = Path(tempfile.mkdtemp(prefix="bench_sweep_cal_"))
        Calibration(thresholds={"TE": 0.9}, rate=0.05, num_samples=0).save(cal)
        spec = RunSpec(SCENARIO, predictor="kinematic", calibration=str(cal), overrides=over,
                       end_after_cleared_s=margin)  # fmt: skip
        return spec, "kinematic"


def _metrics(records: list[dict]) -> dict[str, str]:
    return {
        f"{r['seed']}/{r['policy']}": json.dumps(r.get("metrics"), sort_keys=True) for r in records
    }


def _mean(values: list[float]) -> float:
    return round(sum(values) / max(len(values), 1), 2)


def _cpu_cost(records: list[dict]) -> list[float]:
    """CPU seconds of each cell: its own process' time, plus its share of a shared warm-up."""
    shared = {}
    for r in records:
        if r["warmup"] == "shared":
            shared[r["seed"]] = shared.get(r["seed"], 0) + 1
    return [
        r["timings"]["cpu"]
        + (r["timings"]["warmup_cpu"] / shared[r["seed"]] if r["warmup"] == "shared" else 0.0)
        for r in records
    ]


def _one_sweep(quick: bool, variant: str, workers: int) -> dict:
    from sim.experiments.sweep import run_sweep

    share, margin = VARIANTS[variant]
    spec, predictor = _spec(quick, margin)
    policies = list(QUICK_POLICIES if quick else POLICIES)
    if predictor == "kinematic":
        policies = [p for p in policies if not p.startswith("gated:") or p == "gated:TE"]
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        tic = time.perf_counter()
        records = run_sweep(spec, [0.0], 1 if quick else 2, policies, tmp, workers=workers,
                            progress=False, share_warmup=share)  # fmt: skip
        wall = time.perf_counter() - tic
    ok = [r for r in records if r.get("status") == "ok"]
    # a shared cell's own work starts after its group's warm-up: count the warm-up in
    first = min(r["started_at"] - (r["timings"]["warmup"] if r["warmup"] == "shared" else 0.0)
                for r in ok)  # fmt: skip
    span = max(r["finished_at"] for r in ok) - first
    return {
        "predictor": predictor,
        "cells": len(records),
        "errors": len(records) - len(ok),
        "wall_s": round(wall, 1),
        "cells_per_hour": round(3600.0 * len(records) / wall, 1),
        "cells_per_hour_workers_up": round(3600.0 * len(ok) / span, 1),
        "cell_s_in_worker": _mean([r["timings"]["total"] for r in ok]),
        "cpu_s_per_cell": _mean(_cpu_cost(ok)),
        "warmup_s": _mean([r["timings"]["warmup"] for r in ok]),
        "episode_s_mean": _mean([r["metrics"]["duration_s"] for r in ok]),
        "ended_cleared": sum(r["metrics"].get("ended") == "cleared" for r in ok),
        "load_avg": round(load, 2),
        "_metrics": _metrics(records),
    }


def run(quick: bool = False) -> dict:
    """The figures of the module docstring."""
    results: dict[int, dict[str, dict]] = {1: {}, 2: {}}
    for workers in (1, 2):
        for variant in VARIANTS:
            results[workers][variant] = _one_sweep(quick, variant, workers)
    out: dict = {"scenario": SCENARIO, "level": 0.0, "margin_s": MARGIN_S, "quick": quick}
    for workers, runs in results.items():
        base, base_up = runs["own"]["cells_per_hour"], runs["own"]["cells_per_hour_workers_up"]
        for variant, r in runs.items():
            ref = runs["own_early" if variant.endswith("early") else "own"]["_metrics"]
            r["same_cells_as_own"] = r["_metrics"] == ref
            r["speedup"] = round(r["cells_per_hour"] / base, 3)
            r["speedup_workers_up"] = round(r["cells_per_hour_workers_up"] / base_up, 3)
            r["cpu_speedup"] = round(runs["own"]["cpu_s_per_cell"] / r["cpu_s_per_cell"], 3)
            r["cells_per_hour_2_free_cores"] = round(2 * 3600.0 / r["cpu_s_per_cell"], 1)
        out[f"workers_{workers}"] = {v: {k: x for k, x in r.items() if k != "_metrics"}
                                     for v, r in runs.items()}  # fmt: skip
    for variant in VARIANTS:
        one, two = results[1][variant], results[2][variant]
        out[f"speedup_2w_{variant}"] = round(two["cells_per_hour"] / one["cells_per_hour"], 3)
    out["load_avg_after"] = round(os.getloadavg()[0], 2)
    return out


if __name__ == "__main__":
    import sys

    print(json.dumps(run(quick="--quick" in sys.argv), indent=1))
