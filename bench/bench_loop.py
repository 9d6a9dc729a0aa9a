"""Closed-loop speed on ``sumo_cross``: real-time factor of the full loop vs bare world
stepping in the same run, the stage breakdown, the recorder's cost and size, and sweep
throughput with 1 vs 2 worker processes.

Per predictor (``kinematic`` and the shipped GRIP ensemble ``grip`` from
``predictors/weights``, when its weights exist), one episode of ``run_episode`` with the
predictor and every score of the detector every 0.1 s step:

- ``loop_rtf``: simulated seconds per wall second of the loop's stages (world, history =
  sensing + history, predict, detect, plan, record); ``world_rtf``: bare ``SumoWorld.step``
  over the same number of steps in the same run; ``loop_over_world_cost`` = their ratio.
- ``stage_ms_per_step`` and ``stage_share`` (fraction of the loop's time).
- ``loop_rtf_predict_every_2`` (grip): the same with ``LoopConfig.predict_every = 2``.
- ``loop_rtf_tracking`` (grip): the same with the tracker (``LoopConfig.tracking``),
  ``tracking_over_plain_cost``, its loop time per step over the plain loop's, and
  ``stage_ms_per_step_tracking`` (the tracker is in ``history``, its metrics in ``record``).
  ``loop_cpu_rtf_tracking``: the tracked loop's simulated seconds per CPU second of its
  steps and its end (the episode's metrics), without the start-up and warm-up
  (:func:`cpu_loop_rtf`, fastest of ``repeats``): the time a loaded shared host makes the
  process wait for a core is not counted (contention for caches still is).
- ``policy``: ``gated:TE`` with the shipped calibration (``grip``), a fixed TE threshold
  (``kinematic``), or ``ungated`` when the GRIP calibration is not there yet. The detector
  computes the policy's score every step and the full score set of every prediction for the
  online detection in batched passes, all timed in the ``detect`` stage (with a recorder:
  every score every step, as the recorder plots them).
- Each episode (and the bare world stepping) runs ``repeats`` times (2, quick: 1) and the
  fastest run counts: the load of a shared machine only ever slows a run down.

``recording``: per predictor, the same episode again with a ``RerunRecorder`` at
``--record-detail low``: the recorder's share of the loop's time (record-stage time with the
recorder minus without, over the loop time with it; issue 6 budget <= 15 %), the whole
record stage's share (recorder + metrics bookkeeping) and the file's MB per simulated
minute (budget <= 5). The stages exclude the world's start-up and warm-up (``reset``).
For ``grip`` also the loop as ``run --tracking --record`` runs it: ``loop_rtf_tracking_recording``,
its cost over the tracked loop's (``tracking_recording_over_tracking_cost``) and the file's
``mb_per_sim_minute_tracking`` (the tracks are drawn beside the truth).
:func:`loop_figures` gives all of the above without the sweep.

``sweep``: cells per second of the same cells (levels 0 and 1, the preset's episodes) with 1 and 2
worker processes, both through the process pool, one fresh process per cell as every sweep
runs (``sim/experiments/sweep.py``: its start-up and predictor loading are part of each cell's
cost), and the speed-up (target >= 1.8 on 2 free cores; the seconds per cell inside a worker and
the load average show whether the cores were free). The speed-up is given end to end
(``speedup_2w``) and from the first cell's start to the last cell's end
(``speedup_2w_workers_up``, from the cells' wall-clock stamps).
"""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from bench.single_thread import one_torch_thread

SCENARIO = "scenarios/presets/sumo_cross.toml"
STAGES = ("world", "history", "predict", "detect", "plan", "record")


def _fixed_calibration() -> Path:
    from detectors.calibration import Calibration

    tmp = Path(tempfile.mkdtemp(prefix="bench_loop_cal_"))
    Calibration(thresholds={"TE": 0.9}, rate=0.05, num_samples=0).save(tmp)
    return tmp


def _components(name: str):
    """``(predictor, detector, calibration, policy, spec)`` or ``None`` (weights missing)."""
    from sim.experiments.spec import RunSpec, build_components

    def parts(spec: RunSpec, need: bool) -> tuple:
        c = build_components(spec, need_calibration=need)
        return c.predictor, c.detector, c.calibration

    if name == "kinematic":
        spec = RunSpec(SCENARIO, predictor="kinematic", calibration=str(_fixed_calibration()))
        return (*parts(spec, True), "gated:TE", spec)
    spec = RunSpec(SCENARIO, predictor="grip")
    try:
        return (*parts(spec, True), "gated:TE", spec)
    except Exception:
        pass
    try:
        return (*parts(spec, False), "ungated", spec)
    except Exception:
        return None


def _scenario(duration_s: float):
    from scenarios.loader import load_scenario

    sc = load_scenario(SCENARIO, shift_level=0.0)
    ep = sc.episode.model_copy(update={"duration_s": duration_s})
    return sc.model_copy(update={"episode": ep})


def _best_episode(repeats: int, *args, **kwargs):
    """The run of ``run_episode(*args, **kwargs)`` with the least loop time of ``repeats``."""
    from sim.loop.closed_loop import run_episode

    return min((run_episode(*args, **kwargs) for _ in range(repeats)), key=_loop_seconds)


def cpu_rtf(short_s: float, long_s: float, *args, **kwargs) -> float:
    """Simulated seconds per CPU second of the loop, robust to a loaded host: the process's
    CPU time of ``run_episode(scenario, *args, **kwargs)`` on ``sumo_cross`` episodes of
    ``long_s`` and ``short_s`` seconds, their difference over the ``long_s - short_s``
    simulated seconds between them (the start-up and warm-up cancel; the time the process
    waits for a core is not counted). ``run_episode``'s own stage times are wall clock."""
    from sim.loop.closed_loop import run_episode

    cpu = []
    for dur in (short_s, long_s):
        c0 = time.process_time()
        run_episode(_scenario(dur), *args, **kwargs)
        cpu.append(time.process_time() - c0)
    return (long_s - short_s) / max(cpu[1] - cpu[0], 1e-9)


def cpu_loop_rtf(scenario, *args, **kwargs) -> float:
    """Simulated seconds per CPU second of one episode of
    ``ClosedLoop(scenario, *args, **kwargs)``: the process's CPU time from after the reset
    (the world's start-up and warm-up) to the end of ``finish`` (the episode's metrics)."""
    from sim.loop.closed_loop import ClosedLoop

    loop = ClosedLoop(scenario, *args, **kwargs)
    loop.reset()
    c0 = time.process_time()
    while not loop.done:
        loop.step()
    res = loop.finish()
    return res.steps * scenario.episode.step_s / max(time.process_time() - c0, 1e-9)


def _scenario_episode_s() -> float:
    from scenarios.loader import load_scenario

    return load_scenario(SCENARIO, shift_level=0.0).episode.duration_s


def _bare_world(sc, seed: int, steps: int) -> float:
    from sim.worlds.sumo.world import SumoWorld

    with SumoWorld(sc) as world:
        world.reset(seed)
        tic = time.perf_counter()
        n = 0
        while not world.done and n < steps:
            world.step(None)
            n += 1
        return n * sc.episode.step_s / (time.perf_counter() - tic)


def _loop_seconds(res) -> float:
    return sum(res.timings_s[k] for k in STAGES)


def _figures(res, step_s: float, world_rtf: float) -> dict:
    loop_s = _loop_seconds(res)
    rtf = res.steps * step_s / loop_s
    return {
        "steps": res.steps,
        "loop_rtf": round(rtf, 2),
        "world_rtf": round(world_rtf, 2),
        "loop_over_world_cost": round(world_rtf / rtf, 2),
        "stage_ms_per_step": {
            k: round(1000 * res.timings_s[k] / max(res.steps, 1), 3) for k in STAGES
        },
        "stage_share": {k: round(res.timings_s[k] / loop_s, 3) for k in STAGES},
    }


def run(quick: bool = False) -> dict:
    """The figures of the module docstring; the loop runs on one thread (one core), as the
    issue's target and the sweep workers do."""
    with one_torch_thread():
        return _run(quick)


def _run(quick: bool) -> dict:
    out = loop_figures(quick)
    out["sweep"] = _sweep_figures(quick, out)
    return out


def loop_figures(quick: bool = False) -> dict:
    """Everything but ``sweep``: the loop's speed per predictor, with the tracker, and with
    the recorder (call inside :func:`run`'s one-thread setting, or set it yourself)."""
    from sim.loop.closed_loop import run_episode
    from sim.loop.config import LoopConfig
    from sim.recording.rerun_recorder import RerunRecorder

    duration = 15.0 if quick else 40.0
    repeats = 1 if quick else 2
    sc = _scenario(duration)
    step_s = sc.episode.step_s
    cfg = LoopConfig(stop_when_ego_gone=False)
    out: dict = {
        "scenario": SCENARIO,
        "duration_s": duration,
        "repeats": repeats,
        "target_loop_rtf": 20.0,
    }
    world_rtf = None
    runs, runs_tracked = {}, {}
    for name in ("kinematic", "grip"):
        comps = _components(name)
        if comps is None:
            out[name] = {"skipped": "no weights in predictors/weights"}
            continue
        pred, det, cal, policy, spec = comps
        res = _best_episode(repeats, sc, 1, policy, pred, det, cal, config=cfg)
        if world_rtf is None:
            world_rtf = max(_bare_world(sc, 1, res.steps) for _ in range(repeats))
        out[name] = {"policy": policy, **_figures(res, step_s, world_rtf)}
        runs[name] = (pred, det, cal, policy, res)
        if name == "grip":  # the cheaper setting: predict and score every other step
            half_cfg = replace(cfg, predict_every=2)
            half = _best_episode(repeats, sc, 1, policy, pred, det, cal, config=half_cfg)
            out[name]["loop_rtf_predict_every_2"] = round(
                half.steps * step_s / _loop_seconds(half), 2
            )
            # the tracker in the loop (issue 16's bar: still >= 20x real time)
            tracked = _best_episode(
                repeats, sc, 1, policy, pred, det, cal, config=replace(cfg, tracking=True)
            )
            runs_tracked[name] = tracked
            out[name]["loop_rtf_tracking"] = round(
                tracked.steps * step_s / _loop_seconds(tracked), 2
            )
            out[name]["tracking_over_plain_cost"] = round(
                _loop_seconds(tracked) / tracked.steps / (_loop_seconds(res) / res.steps), 3
            )
            out[name]["stage_ms_per_step_tracking"] = _figures(tracked, step_s, world_rtf)[
                "stage_ms_per_step"
            ]  # the tracker runs in history, its metrics in record
            out[name]["loop_cpu_rtf_tracking"] = round(
                max(
                    cpu_loop_rtf(sc, 1, policy, pred, det, cal, config=replace(cfg, tracking=True))
                    for _ in range(repeats)
                ),
                2,
            )

    # the recorder at --record-detail low: the same episode again with a RerunRecorder (the
    # recorder does not change what happens, so the difference is the recorder's cost)
    out["recording"] = {"detail": "low", "budget_share": 0.15, "budget_mb_per_min": 5.0}
    for name, (pred, det, cal, policy, bare) in runs.items():
        with tempfile.TemporaryDirectory(prefix="bench_loop_rrd_") as tmp:
            path = Path(tmp) / "run.rrd"
            rec = run_episode(sc, 1, policy, pred, det, cal, RerunRecorder(path), config=cfg)
            size_mb = path.stat().st_size / 1e6
        loop_rec = _loop_seconds(rec)
        recorder_s = max(0.0, rec.timings_s["record"] - bare.timings_s["record"])
        out["recording"][name] = {
            "recorder_share": round(recorder_s / loop_rec, 3),
            "record_stage_share": round(rec.timings_s["record"] / loop_rec, 3),
            "recorder_ms_per_step": round(1000 * recorder_s / max(rec.steps, 1), 3),
            "loop_rtf_recording": round(rec.steps * step_s / loop_rec, 2),
            "mb_per_sim_minute": round(size_mb / (rec.steps * step_s / 60.0), 2),
        }
        if name == "grip":  # what `run --tracking --record` costs: tracks beside the truth
            track_cfg = replace(cfg, tracking=True)
            with tempfile.TemporaryDirectory(prefix="bench_loop_rrd_") as tmp:
                path = Path(tmp) / "run.rrd"
                both = run_episode(
                    sc, 1, policy, pred, det, cal, RerunRecorder(path), config=track_cfg
                )
                size_mb = path.stat().st_size / 1e6
            tracked_s = _loop_seconds(runs_tracked[name]) / runs_tracked[name].steps
            out["recording"][name].update(
                loop_rtf_tracking_recording=round(both.steps * step_s / _loop_seconds(both), 2),
                tracking_recording_over_tracking_cost=round(
                    _loop_seconds(both) / both.steps / tracked_s, 3
                ),
                mb_per_sim_minute_tracking=round(size_mb / (both.steps * step_s / 60.0), 2),
            )
    return out


def _sweep_figures(quick: bool, out: dict) -> dict:
    """Cells per second of the same cells with 1 and 2 workers (``out``: loop_figures')."""
    from sim.experiments.sweep import run_sweep

    name = "grip" if isinstance(out.get("grip"), dict) and "policy" in out["grip"] else "kinematic"
    comps = _components(name)
    policy, spec = comps[3], comps[4]
    # full mode: 12 cells of the preset's own episodes (60 s warm-up, up to 120 s; 6-20 s of
    # work each), as a real sweep runs them; quick mode: 4 short ones
    levels, seeds = [0.0, 1.0], 2 if quick else 6
    over = {"warmup_s": 10.0, "duration_s": 15.0} if quick else {}
    cell_spec = replace(spec, overrides=over)
    rates, steady, cell_s = {}, {}, {}
    load = os.getloadavg()[0]  # other work on the machine: 2 workers need 2 free cores
    for workers in (1, 2):
        with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
            tic = time.perf_counter()
            cells = run_sweep(
                cell_spec,
                levels,
                seeds,
                [policy],
                tmp,
                workers=workers,
                progress=False,
                report=False,
            )
            rates[workers] = len(cells) / (time.perf_counter() - tic)
            # once the workers are up: first cell started to last cell finished (wall clock)
            span = max(c["finished_at"] for c in cells) - min(c["started_at"] for c in cells)
            steady[workers] = len(cells) / span
            errors = [c for c in cells if c.get("status") != "ok"]
            inside = [c["timings"]["total"] for c in cells if c.get("status") == "ok"]
            cell_s[workers] = sum(inside) / max(len(inside), 1)
    return {
        "predictor": name,
        "policy": policy,
        "cells": len(cells),
        "episode_s": over.get("duration_s", _scenario_episode_s()),
        "errors": len(errors),
        "cells_per_s_1w": round(rates[1], 3),
        "cells_per_s_2w": round(rates[2], 3),
        "speedup_2w": round(rates[2] / rates[1], 2),
        # the same without the pool's start-up: what a long sweep sees
        "speedup_2w_workers_up": round(steady[2] / steady[1], 2),
        # seconds per cell inside a worker: equal at 1 and 2 workers when 2 cores are free
        "cell_s_in_worker_1w": round(cell_s[1], 2),
        "cell_s_in_worker_2w": round(cell_s[2], 2),
        "load_avg_1min_before": round(load, 2),
        "target_speedup_2w": 1.8,
    }


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(run(quick="--quick" in sys.argv), indent=1))
