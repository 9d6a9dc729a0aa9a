"""The task-relevant gate's cost (``task:TE``, :mod:`sim.gating.task`) against the loop's.

One ``sumo_cross`` episode per shift level (0 and 1; 40 s, quick: 15 s) with the shipped GRIP
ensemble, driven by ``gated:TE`` at the shipped gate threshold. A shadow policy hands every
step's input also to a ``task:TE`` gate at the same threshold and to the full task relevance
of every relevant agent (what ``calibrate-gate`` computes per step), and times both apart
from the loop. Per level:

- ``loop_ms_per_step``: the loop's stages per step (world, history, predict, detect, plan,
  record; the shadow's own work excluded);
- ``task_gate_ms_per_step``: ``TaskGated.decide`` (it tests only the relevant agents above the
  threshold); ``task_share``: that over the loop's time (what ``task:TE`` adds to a run);
- ``full_relevance_ms_per_step`` and ``full_share``: testing every relevant agent every step;
- ``alarm_steps``: steps where a relevant agent was above the threshold (the lazy gate's work).

Times on a shared machine are noisy; the shares compare costs measured in the same run.
"""

from __future__ import annotations

import os
import time

from bench.single_thread import one_torch_thread

SCENARIO = "scenarios/presets/sumo_cross.toml"
STAGES = ("world", "history", "predict", "detect", "plan", "record")


def run(quick: bool = False) -> dict:
    """The figures of the module docstring (one torch thread, as sweep workers run)."""
    with one_torch_thread():
        return _run(quick)


def _run(quick: bool) -> dict:
    import numpy as np

    from sim.experiments.spec import RunSpec, build_components
    from sim.gating.policies import GateInput, Policy, TaskGated, make_policy
    from sim.gating.task import task_relevance
    from sim.loop.closed_loop import run_episode

    duration = 15.0 if quick else 40.0
    spec = RunSpec(SCENARIO, predictor="grip", overrides={"duration_s": duration})
    try:
        parts = build_components(spec, need_calibration=True)
    except Exception as exc:  # no shipped weights or calibration: nothing to measure
        return {"skipped": f"{type(exc).__name__}: {exc}"}
    th = parts.calibration.policy_thresholds()
    threshold = float(th["TE"])

    class Shadow(Policy):
        """``gated:TE`` driving; the task gate and the full relevance timed beside it."""

        name = "gated:TE"
        required_scores = ("TE",)

        def __init__(self) -> None:
            self.drive = make_policy("gated:TE", thresholds=th, score_names=("TE",), dt_s=0.1)
            self.task = TaskGated("TE", threshold)
            self.task_s = self.full_s = 0.0
            self.busy = 0

        def reset(self, seed: int) -> None:
            self.drive.reset(seed)
            self.task.reset(seed)

        def _decide(self, inp: GateInput):
            tic = time.perf_counter()
            self.task.decide(inp)
            self.task_s += time.perf_counter() - tic
            if inp.prediction is not None and inp.relevant is not None and inp.route is not None:
                vals = np.asarray(inp.scores["TE"])
                self.busy += bool(np.any(inp.relevant & (vals > threshold)))
                tic = time.perf_counter()
                task_relevance(
                    inp.observed, inp.route, inp.road_map.conflict_zones, inp.prediction,
                    inp.relevant,
                )  # fmt: skip
                self.full_s += time.perf_counter() - tic
            return self.drive.decide(inp)

    out: dict = {"scenario": SCENARIO, "duration_s": duration, "threshold_TE": threshold}
    for level in (0.0, 1.0):
        shadow = Shadow()
        res = run_episode(
            spec.scenario_at(level), 1, shadow, parts.predictor, parts.detector, parts.calibration
        )
        loop_s = sum(res.timings_s[k] for k in STAGES) - shadow.task_s - shadow.full_s
        steps = max(res.steps, 1)
        out[f"level_{level:g}"] = {
            "steps": res.steps,
            "loop_ms_per_step": round(1000 * loop_s / steps, 3),
            "task_gate_ms_per_step": round(1000 * shadow.task_s / steps, 3),
            "task_share": round(shadow.task_s / loop_s, 4),
            "full_relevance_ms_per_step": round(1000 * shadow.full_s / steps, 3),
            "full_share": round(shadow.full_s / loop_s, 4),
            "alarm_steps": shadow.busy,
        }
    out["load_avg_1min"] = round(os.getloadavg()[0], 2)
    return out


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(run(quick="--quick" in sys.argv), indent=1))
