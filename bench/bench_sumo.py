"""SUMO backend speed: ``SumoWorld.step`` (with snapshot building) vs bare libsumo stepping.

Scenario: like the in-distribution preset (a signalized 4-arm junction, 2 lanes, 600 road
users/h/approach, mixed traffic with pedestrians, crossings on), built in code. Both loops run
the same SUMO command line (``SumoWorld.sumo_args``) from the same seed, with the ego disabled
so they simulate exactly the same agents:

- bare: ``libsumo.load`` + the same two context subscriptions on the junction (vehicles and
  persons within the radius), each step ``simulationStep`` and reading every agent's position,
  speed and angle into numpy arrays;
- world: ``SumoWorld.step`` (ids, kinds, sizes, centres, headings, accelerations, route
  maneuvers, collisions, signal states -> ``Snapshot``).

``world_over_bare`` = time per world step / time per bare step (target <= 2). Rounds alternate
between the loops; the fastest round of each is used (least disturbed on a shared machine).
A world with the ego (the closed-loop case) is timed too, as ``world_ego_steps_per_s``.
"""

from __future__ import annotations

import time

import libsumo
import numpy as np

from scenarios.spec import Demand, Ego, Episode, Network, Scenario
from sim.worlds.sumo.snapshot import PERSON_VARS
from sim.worlds.sumo.world import SumoWorld

SEED = 5
tc = libsumo.constants
BARE_VARS = [tc.VAR_POSITION, tc.VAR_SPEED, tc.VAR_ANGLE]


def bench_scenario(ego: bool, duration_s: float) -> Scenario:
    return Scenario(
        name="bench_sumo",
        network=Network(lanes=2, approach_length_m=200.0, crossings=True),
        demand=Demand(flow_vph=600.0),
        ego=Ego(enabled=ego, approach="south", turn="left"),
        episode=Episode(warmup_s=60.0, duration_s=duration_s, radius_m=70.0),
    )


def _time_world(world: SumoWorld, steps: int) -> tuple[float, float]:
    world.reset(SEED)
    agents = 0
    start = time.perf_counter()
    for _ in range(steps):
        agents += world.step(0.0).num_agents
    return (time.perf_counter() - start) / steps, agents / steps


def _time_bare(world: SumoWorld, steps: int) -> tuple[float, float]:
    ep = world.scenario.episode
    libsumo.load(world.sumo_args(SEED))
    jid = world.junction_id
    libsumo.junction.subscribeContext(jid, tc.CMD_GET_VEHICLE_VARIABLE, ep.radius_m, BARE_VARS)
    libsumo.junction.subscribeContext(
        jid, tc.CMD_GET_PERSON_VARIABLE, ep.radius_m, list(PERSON_VARS[:3])
    )
    warm_steps = max(1, round(ep.warmup_s / ep.step_s))  # as SumoWorld.reset
    libsumo.simulationStep(libsumo.simulation.getTime() + warm_steps * ep.step_s)
    agents = 0
    start = time.perf_counter()
    for _ in range(steps):
        libsumo.simulationStep()
        res = libsumo.junction.getContextSubscriptionResults(jid)
        values = list(res.values())
        xy = np.array([v[tc.VAR_POSITION] for v in values], dtype=float).reshape(-1, 2)
        speed = np.array([v[tc.VAR_SPEED] for v in values], dtype=float)
        angle = np.array([v[tc.VAR_ANGLE] for v in values], dtype=float)
        assert xy.shape[0] == speed.shape[0] == angle.shape[0]
        agents += xy.shape[0]
    return (time.perf_counter() - start) / steps, agents / steps


def run(quick: bool = False) -> dict:
    steps = 300 if quick else 1500
    rounds = 2 if quick else 3
    duration = steps * 0.1 + 1.0
    world_t, bare_t = [], []
    with SumoWorld(bench_scenario(ego=False, duration_s=duration)) as world:
        for r in range(rounds):
            order = (_time_world, _time_bare) if r % 2 == 0 else (_time_bare, _time_world)
            for fn in order:
                dt, agents = fn(world, steps)
                (world_t if fn is _time_world else bare_t).append((dt, agents))
    with SumoWorld(bench_scenario(ego=True, duration_s=duration)) as world:
        ego_t, _ = _time_world(world, steps)
    w, w_agents = min(world_t)
    b, b_agents = min(bare_t)
    return {
        "steps": steps,
        "rounds": rounds,
        "agents_per_step_world": round(w_agents, 2),
        "agents_per_step_bare": round(b_agents, 2),
        "world_steps_per_s": round(1.0 / w, 1),
        "bare_steps_per_s": round(1.0 / b, 1),
        "world_ego_steps_per_s": round(1.0 / ego_t, 1),
        "world_over_bare": round(w / b, 3),
        "target_world_over_bare": 2.0,
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=2))
