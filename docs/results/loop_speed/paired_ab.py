"""Paired A/B in one process of the planners and of the gate's relevance test: every step of
a closed-loop episode (this tree's code) the planner in charge plans twice on the same
inputs, once with this tree's ``sim.planning`` and once with a baseline's (loaded as the
package ``old_planning`` from a checkout), in alternating order, CPU time
(``time.process_time``) of each; the same for ``relevant_agents`` (this tree's
``sim.gating.gate`` against the baseline's, loaded as ``old_gate``). The two answers must be
equal bit for bit (else the script stops). Pairing step by step cancels most of the shared
host's load, which swings whole-episode CPU figures by +-30 %.

Usage (from the repository root; BASE a checkout of the baseline, e.g. ``git archive
c420d6c | tar -x -C /tmp/base``)::

    OMP_NUM_THREADS=1 PYTHONPATH=. nice -n 10 \\
        python docs/results/loop_speed/paired_ab.py BASE > paired_ab.json
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

import sim.loop.prediction_stage as stage_mod
from sim.experiments.spec import RunSpec, build_components
from sim.gating.policies import needs_calibration
from sim.loop.closed_loop import ClosedLoop
from sim.loop.config import LoopConfig

CASES = [  # (level, policy, duration_s, seed)
    (0.0, "gated:TE", 40.0, 1),
    (1.0, "gated:TE", 40.0, 1),
    (1.0, "fallback", 30.0, 1),
    (1.0, "oracle", 30.0, 2),
]


def load_old_planning(base: Path):
    """The baseline's ``sim/planning`` as the package ``old_planning`` (its imports of its
    own modules renamed; everything else, unchanged here, is shared)."""
    tmp = Path(tempfile.mkdtemp(prefix="old_planning_"))
    dst = tmp / "old_planning"
    shutil.copytree(base / "sim" / "planning", dst)
    for f in dst.glob("*.py"):
        f.write_text(re.sub(r"\bsim\.planning\b", "old_planning", f.read_text()))
    sys.path.insert(0, str(tmp))
    return importlib.import_module("old_planning.planner")


def load_old_gate(base: Path):
    """The baseline's ``sim/gating/gate.py`` as the module ``old_gate``."""
    spec = importlib.util.spec_from_file_location("old_gate", base / "sim/gating/gate.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["old_gate"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


class PairedRelevance:
    """``relevant_agents`` of both trees, alternating which goes first; this tree's answer."""

    def __init__(self, new, old) -> None:
        self.new, self.old = new, old
        self.cpu = {"new": 0.0, "old": 0.0}
        self.calls = 0

    def __call__(self, *args):
        order = ("new", "old") if self.calls % 2 == 0 else ("old", "new")
        out = {}
        for k in order:
            c0 = time.process_time()
            out[k] = (self.new if k == "new" else self.old)(*args)
            self.cpu[k] += time.process_time() - c0
        self.calls += 1
        if out["new"].tobytes() != out["old"].tobytes():
            raise SystemExit(f"relevance differs at call {self.calls}")
        return out["new"]


class Paired:
    """Plans with both planners, alternating which goes first; returns this tree's plan."""

    def __init__(self, new, old) -> None:
        self.new, self.old, self.name = new, old, new.name
        self.cpu = {"new": 0.0, "old": 0.0}
        self.calls = 0

    def reset(self) -> None:
        self.new.reset()
        self.old.reset()

    def plan(self, *args):
        order = ("new", "old") if self.calls % 2 == 0 else ("old", "new")
        out = {}
        for k in order:
            p = self.new if k == "new" else self.old
            c0 = time.process_time()
            out[k] = p.plan(*args)
            self.cpu[k] += time.process_time() - c0
        self.calls += 1
        a, b = out["new"], out["old"]
        same = (a.accel_mps2, a.candidate, a.reason) == (b.accel_mps2, b.candidate, b.reason)
        for f in ("planned_speed_mps", "planned_s_m", "planned_xy"):
            same &= getattr(a, f).tobytes() == getattr(b, f).tobytes()
        if not same:
            raise SystemExit(f"plans differ at call {self.calls}: {a} vs {b}")
        return a


def main(base: Path) -> dict:
    torch.set_num_threads(1)
    old = load_old_planning(base)
    old_gate = load_old_gate(base)
    new_relevance = stage_mod.relevant_agents
    out: dict = {"load_before": os.getloadavg()}
    for level, policy, dur, seed in CASES:
        spec = RunSpec("scenarios/presets/sumo_cross.toml", None, "grip", None, None, 1)
        sc = spec.scenario_at(level)
        sc = sc.model_copy(update={"episode": sc.episode.model_copy(update={"duration_s": dur})})
        parts = build_components(spec, need_calibration=needs_calibration(policy))
        loop = ClosedLoop(
            sc, seed, policy, parts.predictor, parts.detector, parts.calibration,
            config=LoopConfig(tracking=True, stop_when_ego_gone=False),
        )  # fmt: skip
        cfg = loop.nominal.config
        loop.nominal = Paired(loop.nominal, old.SpeedPlanner(cfg, conservative=False))
        loop.fallback = Paired(loop.fallback, old.SpeedPlanner(cfg, conservative=True))
        rel = stage_mod.relevant_agents = PairedRelevance(new_relevance, old_gate.relevant_agents)
        loop.reset()
        while not loop.done:
            loop.step()
        res = loop.finish()
        row = {"steps": res.steps}
        for name in ("nominal", "fallback"):
            p = getattr(loop, name)
            if p.calls:
                row[name] = {
                    "calls": p.calls,
                    "old_ms_per_call": round(1e3 * p.cpu["old"] / p.calls, 3),
                    "new_ms_per_call": round(1e3 * p.cpu["new"] / p.calls, 3),
                    "old_over_new": round(p.cpu["old"] / max(p.cpu["new"], 1e-12), 3),
                }
        both = {k: loop.nominal.cpu[k] + loop.fallback.cpu[k] for k in ("old", "new")}
        row["plan_ms_per_step"] = {k: round(1e3 * v / res.steps, 3) for k, v in both.items()}
        row["old_over_new"] = round(both["old"] / both["new"], 3)
        row["relevance_ms_per_call"] = {
            k: round(1e3 * v / max(rel.calls, 1), 3) for k, v in rel.cpu.items()
        }
        row["relevance_old_over_new"] = round(rel.cpu["old"] / max(rel.cpu["new"], 1e-12), 3)
        out[f"level{level:g}:{policy}:{dur:g}s:seed{seed}"] = row
        print(json.dumps(row), file=sys.stderr)
    out["load_after"] = os.getloadavg()
    out["numpy"] = np.__version__
    return out


if __name__ == "__main__":
    print(json.dumps(main(Path(sys.argv[1])), indent=1))
