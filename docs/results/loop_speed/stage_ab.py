"""A/B of the closed loop's CPU time per step by stage: a baseline tree against this one,
alternating episode by episode (each in a fresh process, so each imports its own tree).

Each episode: ``sumo_cross`` at a shift level, GRIP, a policy, the tracker on, one torch
thread; the world's start-up and warm-up (``reset``) excluded. Stage times are CPU seconds
(``time.process_time``, patched in for the loop's ``perf_counter``): the shared host's load
swings wall-clock figures by 2x. The fastest round of each variant and case counts.

Usage (from the repository root; BASE is a checkout of the baseline, e.g. ``git archive
c420d6c | tar -x -C /tmp/base``)::

    OMP_NUM_THREADS=1 nice -n 10 python docs/results/loop_speed/stage_ab.py BASE ROUNDS \\
        [BRANCH] > stage_ab.json

(``BRANCH``: a checkout of the tree under test, by default the one holding this script.)
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

CASES = [  # (level, policy, duration_s, seed)
    (0.0, "gated:TE", 40.0, 1),
    (1.0, "gated:TE", 40.0, 1),
    (1.0, "fallback", 30.0, 1),
    (1.0, "oracle", 30.0, 2),
]

WORKER = r"""
import json, sys, time, types
import torch
torch.set_num_threads(1)
import sim.loop.closed_loop as lm, sim.loop.prediction_stage as ps
cpu = types.SimpleNamespace(perf_counter=time.process_time)
lm.time = cpu
ps.time = cpu
from sim.experiments.spec import RunSpec, build_components
from sim.gating.policies import needs_calibration
from sim.loop.closed_loop import ClosedLoop
from sim.loop.config import LoopConfig
level, policy, dur, seed = float(sys.argv[1]), sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
spec = RunSpec("scenarios/presets/sumo_cross.toml", None, "grip", None, None, 1)
sc = spec.scenario_at(level)
sc = sc.model_copy(update={"episode": sc.episode.model_copy(update={"duration_s": dur})})
parts = build_components(spec, need_calibration=needs_calibration(policy))
loop = ClosedLoop(sc, seed, policy, parts.predictor, parts.detector, parts.calibration,
                  config=LoopConfig(tracking=True, stop_when_ego_gone=False))
loop.reset()
c0 = time.process_time()
while not loop.done:
    loop.step()
res = loop.finish()
cpu_s = time.process_time() - c0
t = {k: v for k, v in loop.timings.items() if k != "reset"}
print(json.dumps({"steps": res.steps, "cpu_s": cpu_s, "stages_s": t}))
"""


def run(tree: Path, case: tuple) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1")
    out = subprocess.run(
        [sys.executable, "-c", WORKER, *map(str, case)],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(base: Path, rounds: int, branch: Path | None = None) -> dict:
    here = Path(__file__).resolve().parents[3] if branch is None else branch.resolve()
    trees = {"base": base.resolve(), "branch": here}
    rows: dict[str, dict[str, list]] = {}
    load_before = os.getloadavg()
    for _ in range(rounds):
        for case in CASES:
            key = f"level{case[0]:g}:{case[1]}:{case[2]:g}s:seed{case[3]}"
            for name, tree in trees.items():  # alternating A, B
                rows.setdefault(key, {}).setdefault(name, []).append(run(tree, case))
    out: dict = {"rounds": rounds, "load_before": load_before}
    for key, by in rows.items():
        best = {n: min(r, key=lambda x: x["cpu_s"]) for n, r in by.items()}
        per = {
            n: {k: round(1000.0 * v / b["steps"], 3) for k, v in b["stages_s"].items()}
            for n, b in best.items()
        }
        for n, b in best.items():
            per[n]["total"] = round(1000.0 * b["cpu_s"] / b["steps"], 3)
            per[n]["rtf_cpu"] = round(b["steps"] * 0.1 / b["cpu_s"], 2)
        ratio = {
            k: round(per["base"][k] / per["branch"][k], 3) for k in per["base"] if per["branch"][k]
        }
        out[key] = {"steps": best["branch"]["steps"], "ms_per_step": per, "base_over_branch": ratio}
    out["load_after"] = os.getloadavg()
    return out


if __name__ == "__main__":
    branch = Path(sys.argv[3]) if len(sys.argv) > 3 else None  # default: this tree
    print(json.dumps(main(Path(sys.argv[1]), int(sys.argv[2]), branch), indent=1))
