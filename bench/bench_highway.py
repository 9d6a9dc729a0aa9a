"""highway-env backend speed: HighwayWorld.step vs bare ``env.step`` on the same config.

Both loops run the ``highway_intersection`` preset from the same seed, so they simulate the
same traffic (the world is deterministic and the ego command is the same constant): the
baseline calls the underlying ``SpecIntersectionEnv.step`` directly after ``world.reset``;
the world loop calls ``HighwayWorld.step`` (env.step + collision pairing + snapshot). The
figure of merit is ``world_over_bare`` = time per world step / time per bare step
(target <= 1.3). Rounds alternate between the two (and which goes first); the fastest
round of each is used, as the least disturbed by other processes on a shared machine. The
world's own per-step cost (collision pairing + snapshot building on the final state) is also
timed in isolation as ``world_overhead_us_per_step``.
"""

from __future__ import annotations

import statistics
import time

from scenarios.loader import load_scenario
from sim.worlds.highway import HighwayWorld

SEED = 11
EGO_ACCEL_MPS2 = 0.3


def _time_bare(world: HighwayWorld, steps: int) -> float:
    world.reset(SEED)
    env, action = world.env, world.action_of(EGO_ACCEL_MPS2)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    return (time.perf_counter() - start) / steps


def _time_world(world: HighwayWorld, steps: int) -> tuple[float, float]:
    world.reset(SEED)
    agents = 0
    start = time.perf_counter()
    for _ in range(steps):
        agents += world.step(EGO_ACCEL_MPS2).num_agents
    return (time.perf_counter() - start) / steps, agents / steps


def _time_overhead(world: HighwayWorld, repeats: int) -> float:
    """Seconds per call of what the world adds to env.step (on the current state)."""
    start = time.perf_counter()
    for _ in range(repeats):
        world._snapshot(world._new_collisions())
    return (time.perf_counter() - start) / repeats


def run(quick: bool = False) -> dict:
    """Steps/s of both loops and their ratio (JSON-able)."""
    scenario = load_scenario("highway_intersection")
    steps = 100 if quick else round(scenario.episode.duration_s / scenario.episode.step_s)
    rounds = 3 if quick else 7
    bare, world_t, agents = [], [], 0.0
    with HighwayWorld(scenario) as world:
        _time_world(world, 10)  # warm caches and imports
        for r in range(rounds):
            if r % 2:
                bare.append(_time_bare(world, steps))
            t, agents = _time_world(world, steps)
            world_t.append(t)
            if not r % 2:
                bare.append(_time_bare(world, steps))
        overhead_s = _time_overhead(world, 200)
    bare_s, world_s = min(bare), min(world_t)
    return {
        "scenario": scenario.name,
        "steps_per_round": steps,
        "rounds": rounds,
        "mean_agents_in_snapshot": round(agents, 2),
        "bare_env_steps_per_s": round(1.0 / bare_s, 1),
        "world_steps_per_s": round(1.0 / world_s, 1),
        "world_over_bare": round(world_s / bare_s, 3),
        "world_over_bare_median": round(statistics.median(world_t) / statistics.median(bare), 3),
        "world_overhead_us_per_step": round(overhead_s * 1e6, 1),
        "overhead_share_of_bare_step": round(overhead_s / bare_s, 4),
        "target_world_over_bare": 1.3,
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))
