"""Closed-loop speed: real-time factor of the full loop vs bare world stepping, stage
breakdown, and sweep throughput with 1 vs 2 worker processes.

- ``loop_rtf``: simulated seconds per wall second of ``run_episode`` on ``sumo_cross``
  (predictor + every score of the detector every 0.1 s step, gated:TE policy), and the
  same episode length of bare ``SumoWorld.step`` in the same run (``world_rtf``).
- ``stage_share``: fraction of the loop's time per stage (world, history, predict,
  detect, plan, record).
- ``sweep_speedup_2w``: cells per second with 2 workers over 1 worker (same cells).

The predictor is the shipped GRIP ensemble when its weights and calibration exist,
otherwise the kinematic baseline with a fixed TE threshold (reported as ``predictor``).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

SCENARIO = "scenarios/presets/sumo_cross.toml"


def _components():
    from detectors.calibration import Calibration
    from sim.sweep import SweepSpec, load_components

    try:
        pred, det, cal = load_components(SweepSpec(SCENARIO), need_calibration=True)
        return "grip", pred, det, cal, None
    except Exception:
        tmp = Path(tempfile.mkdtemp(prefix="bench_loop_cal_"))
        Calibration(thresholds={"TE": 0.9}, rate=0.05, num_samples=0).save(tmp)
        spec = SweepSpec(SCENARIO, predictor="kinematic", calibration=str(tmp))
        pred, det, cal = load_components(spec, need_calibration=True)
        return "kinematic", pred, det, cal, tmp


def _scenario(duration_s: float):
    from scenarios.loader import load_scenario

    sc = load_scenario(SCENARIO, shift_level=0.0)
    ep = sc.episode.model_copy(update={"duration_s": duration_s})
    return sc.model_copy(update={"episode": ep})


def _bare_world(sc, seed: int, steps: int) -> float:
    from sim.sumo.world import SumoWorld

    with SumoWorld(sc) as world:
        world.reset(seed)
        tic = time.perf_counter()
        n = 0
        while not world.done and n < steps:
            world.step(None)
            n += 1
        return n * sc.episode.step_s / (time.perf_counter() - tic)


def run(quick: bool = False) -> dict:
    from sim.loop import LoopConfig, run_episode
    from sim.sweep import run_sweep

    name, pred, det, cal, cal_dir = _components()
    duration = 15.0 if quick else 40.0
    sc = _scenario(duration)
    res = run_episode(
        sc, 1, "gated:TE", pred, det, cal, config=LoopConfig(stop_when_ego_gone=False)
    )
    loop_s = sum(v for k, v in res.timings_s.items() if k != "total")
    sim_s = res.steps * sc.episode.step_s
    world_rtf = _bare_world(sc, 1, res.steps)
    out = {
        "predictor": name,
        "steps": res.steps,
        "loop_rtf": round(sim_s / loop_s, 2),
        "loop_rtf_incl_metrics": round(sim_s / res.timings_s["total"], 2),
        "world_rtf": round(world_rtf, 2),
        "loop_over_world_cost": round(world_rtf / (sim_s / loop_s), 2),
        "stage_ms_per_step": {
            k: round(1000 * v / max(res.steps, 1), 3)
            for k, v in res.timings_s.items()
            if k != "total"
        },
        "stage_share": {k: round(v / loop_s, 3) for k, v in res.timings_s.items() if k != "total"},
        "target_loop_rtf": 20.0,
    }

    # sweep throughput: the same cells with 1 and 2 workers
    # both through worker processes (same start-up cost), cells long enough to amortise it
    levels, seeds = [0.0, 1.0], 2 if quick else 4
    over = {"warmup_s": 10.0, "duration_s": 15.0 if quick else 25.0}
    spec = dict(
        predictor=name,
        calibration=str(cal_dir) if cal_dir else None,
        overrides=over,
        progress=False,
        report=False,
        pool_always=True,
    )
    rates = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
            tic = time.perf_counter()
            cells = run_sweep(SCENARIO, levels, seeds, ["gated:TE"], tmp, workers=workers, **spec)
            rates[workers] = len(cells) / (time.perf_counter() - tic)
    out["sweep_cells_per_s_1w"] = round(rates[1], 3)
    out["sweep_cells_per_s_2w"] = round(rates[2], 3)
    out["sweep_speedup_2w"] = round(rates[2] / rates[1], 2)
    out["target_sweep_speedup_2w"] = 1.8
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=1))
