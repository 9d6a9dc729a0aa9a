"""One sumo_cross episode traced step by step around the ego's crossing: per step the ego's
position past its stop line (m), speed, the plan's reason, the signal ahead and its
remaining time (libsumo's next switch, ground truth), and the ego's leader (libsumo).

``python trace_episode.py '{"seed": 37, "policy": "fallback"}'`` prints one JSON line per
step in which the ego is within 30 m of its stop line (and a last summary line). Keys as
``episode_diagnosis.py``: ``seed``, ``policy``, ``level``, and any ``PlannerConfig`` field.
"""

import dataclasses
import json
import sys

import libsumo

from sim.experiments.spec import RunSpec, build_components
from sim.loop.closed_loop import ClosedLoop
from sim.loop.config import LoopConfig
from sim.planning import planner as planner_module
from sim.planning.planner import fallback_planner, nominal_planner

LAST_GAP: list = [None]
_check_gap = planner_module.check_gap


def _recording_check_gap(observed, route, zones, hyp, ego_s, *args):
    out = _check_gap(observed, route, zones, hyp, ego_s, *args)
    LAST_GAP[0] = (out, observed, route)
    return out


planner_module.check_gap = _recording_check_gap


def main(seed: int, policy: str, level: float = 0.0, window_m: float = 30.0, **planner):
    spec = RunSpec("sumo_cross")
    scenario = spec.scenario_at(level)
    parts = build_components(spec, need_calibration=policy.startswith(("gated", "task")))
    loop = ClosedLoop(scenario, seed, policy, parts.predictor, parts.detector,
                      parts.calibration, config=LoopConfig(tracking=True))  # fmt: skip
    cfg = dataclasses.replace(loop.nominal.config, **planner)
    loop.nominal, loop.fallback = nominal_planner(cfg), fallback_planner(cfg)
    view = loop.reset()
    stop_s = float(loop.road_map.ego_stop_s_m)
    while not loop.done:
        t = view.truth
        if t.has_ego and loop.route is not None:
            s = float(loop.route.project(t.xy[t.ego])[0]) + 0.5 * float(t.size[t.ego, 0])
            if abs(s - stop_s) < window_m:
                row = dict(t=round(view.t_s, 1), front=round(s - stop_s, 2),
                           v=round(float(t.speed[t.ego]), 2), reason=view.plan.reason,
                           sig=view.observed.ego_signal)  # fmt: skip
                try:
                    nxt = libsumo.vehicle.getNextTLS("ego")
                    if nxt:
                        tls = nxt[0][0]
                        now = libsumo.simulation.getTime()
                        row["tl_left_s"] = round(libsumo.trafficlight.getNextSwitch(tls) - now, 1)
                        row["red_in"] = round(float(view.observed.ego_signal_red_in_s), 1)
                        row["phase"] = libsumo.trafficlight.getPhase(tls)
                    lead = libsumo.vehicle.getLeader("ego", 60.0)
                    if lead and lead[0]:
                        row["leader"] = lead[0]
                        row["gap"] = round(lead[1], 1)
                        row["lead_v"] = round(libsumo.vehicle.getSpeed(lead[0]), 2)
                except libsumo.TraCIException:
                    pass
                if LAST_GAP[0] is not None and not LAST_GAP[0][0].clear:
                    g, obs, rt = LAST_GAP[0]
                    i = obs.index_of(g.agent_id)
                    if i >= 0:
                        sd = rt.project(obs.xy[i : i + 1])
                        row["gap_agent"] = [
                            *(g.reason, g.zone, obs.kind_name(i)),
                            round(float(sd[0][0]) - stop_s, 1),
                            *(round(float(sd[1][0]), 1), round(float(obs.speed[i]), 1)),
                        ]
                LAST_GAP[0] = None
                for c in t.collisions:
                    row["collision"] = c.kind
                print(json.dumps(row), flush=True)
        view = loop.step()
    m = loop.finish().metrics
    print(json.dumps(dict(seed=seed, policy=policy, collision=m.get("collision"),
                          coll_t=m.get("collision_time_s"), crossed=m.get("crossed"),
                          min_ttc=m.get("min_ttc_s"))), flush=True)  # fmt: skip


if __name__ == "__main__":
    main(**json.loads(sys.argv[1]))
