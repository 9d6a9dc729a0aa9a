"""A/B of the loop's tracker in one process: the plain loop, the loop with the tracker and
tracking metrics of main before the h-view branch (fb1a39d, read with ``git show``) and with
this tree's, alternating round by round. Per episode: CPU seconds of its steps (a 0.1 s
episode's CPU time subtracted: start-up and warm-up) and wall seconds of the stages. GRIP,
gated:TE, sumo_cross level 0, seed 1, one torch thread. CPU time, since the shared host's load
makes wall-clock figures swing by 2x; the fastest round of each variant counts. Also the
recorder's cost (``--record-detail low``, with and without the tracker: ``recording``,
``tracking_recording``) and the recording's MB per simulated minute.

Usage (from the repository root)::

    OMP_NUM_THREADS=1 PYTHONPATH=. nice -n 10 taskset -c 0 python \\
        docs/results/credible_ego/tracker_speed_ab.py 40 4 > tracker_speed_ab.json
"""

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import torch

import sim.loop.closed_loop as loop_mod
from bench.bench_loop import STAGES, _components, _scenario
from sim.loop.closed_loop import run_episode
from sim.loop.config import LoopConfig
from sim.recording.rerun_recorder import RerunRecorder

BEFORE = "fb1a39d"
SOURCES = {"tracker_old": "sim/perception/tracker.py", "tracking_old": "sim/metrics/tracking.py"}


def load_before(name: str):
    """The module ``SOURCES[name]`` as it was at :data:`BEFORE`."""
    text = subprocess.run(
        ["git", "show", f"{BEFORE}:{SOURCES[name]}"], capture_output=True, text=True, check=True
    ).stdout
    path = Path(tempfile.mkdtemp(prefix="tracker_ab_")) / f"{name}.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def main(duration_s: float, rounds: int) -> dict:
    torch.set_num_threads(1)
    old_tracker, old_metrics = load_before("tracker_old"), load_before("tracking_old")
    now = (loop_mod.Tracker, loop_mod.TrackingMetrics)
    pred, det, cal, policy, _ = _components("grip")
    long_sc, short_sc = _scenario(duration_s), _scenario(0.1)
    base = LoopConfig(stop_when_ego_gone=False)
    tracked = replace(base, tracking=True)
    variants = {
        "plain": (base, now, False),
        "tracking_main": (tracked, (old_tracker.Tracker, old_metrics.TrackingMetrics), False),
        "tracking_branch": (tracked, now, False),
        "recording": (base, now, True),
        "tracking_recording": (tracked, now, True),
    }

    def cpu_of(sc, cfg, record: bool):
        """``(CPU seconds, result, file bytes)`` of one episode."""
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "run.rrd"
            rec = RerunRecorder(path) if record else None
            c0 = time.process_time()
            res = run_episode(sc, 1, policy, pred, det, cal, rec, config=cfg)
            cpu = time.process_time() - c0
            return cpu, res, path.stat().st_size if record else 0

    rows = {k: [] for k in variants}
    metrics = {}
    out = {"duration_s": duration_s, "rounds": rounds, "load_before": os.getloadavg()}
    for r in range(rounds):
        order = list(variants.items()) if r % 2 == 0 else list(reversed(variants.items()))
        for name, (cfg, classes, record) in order:
            loop_mod.Tracker, loop_mod.TrackingMetrics = classes
            c_short, _, _ = cpu_of(short_sc, cfg, record)
            c_long, res, size = cpu_of(long_sc, cfg, record)
            per_step = {k: 1000 * res.timings_s[k] / res.steps for k in ("history", "record")}
            rows[name].append(
                {
                    "cpu_s": c_long - c_short,
                    "wall_s": sum(res.timings_s[k] for k in STAGES),
                    "history_ms": per_step["history"],
                    "record_ms": per_step["record"],
                    "mb_per_sim_min": size / 1e6 / (res.steps * 0.1 / 60.0),
                }
            )
            keys = ("mota", "id_switches", "track_rmse_m", "min_ttc_s", "time_to_cross_s")
            metrics[name] = {k: res.metrics.get(k) for k in keys}
            print(r, name, rows[name][-1], file=sys.stderr, flush=True)
    loop_mod.Tracker, loop_mod.TrackingMetrics = now
    for name, rs in rows.items():
        cpu, wall = min(x["cpu_s"] for x in rs), min(x["wall_s"] for x in rs)
        out[name] = {
            "cpu_s_min": round(cpu, 3),
            "cpu_s_all": [round(x["cpu_s"], 3) for x in rs],
            "cpu_rtf": round(duration_s / cpu, 2),
            "wall_rtf": round(duration_s / wall, 2),
            "history_ms_min": round(min(x["history_ms"] for x in rs), 3),
            "record_ms_min": round(min(x["record_ms"] for x in rs), 3),
            "mb_per_sim_min": round(rs[-1]["mb_per_sim_min"], 2),
        }
    for name in ("tracking_main", "tracking_branch", "recording", "tracking_recording"):
        out[name]["cpu_over_plain"] = round(out[name]["cpu_s_min"] / out["plain"]["cpu_s_min"], 3)
    out["tracking_recording"]["cpu_over_tracking"] = round(
        out["tracking_recording"]["cpu_s_min"] / out["tracking_branch"]["cpu_s_min"], 3
    )
    out["metrics_equal_main_branch"] = metrics["tracking_main"] == metrics["tracking_branch"]
    out["metrics"] = metrics
    out["load_after"] = os.getloadavg()
    return out


if __name__ == "__main__":
    print(json.dumps(main(float(sys.argv[1]), int(sys.argv[2])), indent=1))
