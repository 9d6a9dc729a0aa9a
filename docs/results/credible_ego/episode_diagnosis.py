"""One sumo_cross episode with the planner options given, as one JSON line: the safety
metrics, the plan's reasons step by step, and where the smallest TTC happened.

``python episode_diagnosis.py '{"seed": 5000, "policy": "ungated", "rules": true}'`` (run each
episode in a fresh process: SUMO's junction-model draws depend on the process at shift > 0).
Keys: ``seed``, ``policy``, ``level``, ``rules`` (``PlannerConfig.crossing_rules``), ``axes``,
``turn`` (the ego's movement, default the preset's), ``tracking`` (``LoopConfig.tracking``)
and any other ``PlannerConfig`` field. The rows before 2026-12-17 13:00 UTC were run when
``rules`` and ``tracking`` defaulted to False and the preset's ego turned left.
"""

import collections
import dataclasses
import json
import math
import sys

import numpy as np

from scenarios.spec import Turn
from sim.experiments.spec import RunSpec, build_components
from sim.loop.closed_loop import ClosedLoop
from sim.loop.config import LoopConfig
from sim.planning.planner import fallback_planner, nominal_planner


def run(
    seed: int,
    policy: str,
    level: float = 0.0,
    rules: bool = True,
    axes=None,
    turn: str | None = None,
    tracking: bool = True,
    **planner,
):
    spec = RunSpec("sumo_cross", shift_axes=axes)
    scenario = spec.scenario_at(level)
    if turn is not None:
        ego = scenario.ego.model_copy(update={"turn": Turn(turn)})
        scenario = scenario.model_copy(update={"ego": ego})
    parts = build_components(spec, need_calibration=policy.startswith(("gated", "task")))
    loop = ClosedLoop(
        scenario,
        seed,
        policy,
        parts.predictor,
        parts.detector,
        parts.calibration,
        config=LoopConfig(tracking=tracking),
    )
    cfg = dataclasses.replace(loop.nominal.config, crossing_rules=rules, **planner)
    loop.nominal, loop.fallback = nominal_planner(cfg), fallback_planner(cfg)
    view = loop.reset()
    reasons: collections.Counter = collections.Counter()
    plan_log = []  # (t, reason)
    while not loop.done:
        if view.truth.has_ego:
            plan_log.append((view.t_s, view.plan.reason))
            reasons[view.plan.reason] += 1
        view = loop.step()
    m = loop.finish().metrics
    stop_s = float(loop.road_map.ego_stop_s_m)
    out = dict(
        seed=seed,
        policy=policy,
        level=level,
        rules=rules,
        turn=scenario.ego.turn.value,
        tracking=tracking,
        collision=m.get("collision"),
        coll_t=m.get("collision_time_s"),
        coll_with=m.get("collision_with"),
        coll_v=m.get("collision_ego_speed_mps"),
        min_ttc=m.get("min_ttc_s"),
        crossed=m.get("crossed"),
        ttc_cross=m.get("time_to_cross_s"),
        fb=m.get("gate_fallback_fraction"),
        stop_s=stop_s,
        reasons=dict(reasons),
    )
    encounters = getattr(loop.metrics, "encounters", [])
    if encounters and loop.route is not None:
        worst = min(encounters, key=lambda e: e.min_ttc)
        if math.isfinite(worst.min_ttc):
            t = float(worst.t[int(np.nanargmin(worst.ttc))])
            tracks = loop.metrics.tracks()
            ego, foe = tracks[loop.metrics.ego_id], tracks[worst.foe_id]
            ie, jf = int(np.argmin(abs(ego.t - t))), int(np.argmin(abs(foe.t - t)))
            ego_s = float(loop.route.project(ego.xy[ie])[0])
            foe_s, foe_d = (float(x) for x in loop.route.project(foe.xy[jf])[:2])
            turn = float(np.angle(np.exp(1j * (foe.heading[jf] - ego.heading[ie]))))
            out.update(
                ttc_t=t,
                ttc_foe=worst.foe_id,
                ttc_kind=int(worst.kind),
                ego_s=ego_s - stop_s,  # metres past the stop line
                ego_v=float(ego.speed[ie]),
                foe_ds=foe_s - ego_s,
                foe_d=foe_d,
                foe_v=float(foe.speed[jf]),
                dheading_deg=round(math.degrees(turn)),
                ego_reason=min(plan_log, key=lambda r: abs(r[0] - t))[1] if plan_log else "",
            )
    return out


if __name__ == "__main__":
    print(json.dumps(run(**json.loads(sys.argv[1]))), flush=True)
