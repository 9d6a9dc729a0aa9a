"""Environment steps per second against the ``run`` loop on the same scenario, same run.

``sumo_cross`` (a 20 s warm-up, episodes of ``duration_s``), the shipped GRIP ensemble, the
``ungated`` policy and the tracker in both (the environment's default), seeds 0-3 (quick:
0), each episode of the environment followed by the run's of the same seed, summed per
repeat:

- ``env_steps_per_s``: ``predguard/Intersection-v0`` driven with the loop's own plan
  (``info["plan_accel_mps2"]``, so the ego drives exactly as in the run), steps per second of
  wall time from the reset's return to the episode's end (the observation, reward, cost,
  ``info`` and the final metrics included; the reset excluded);
- ``run_steps_per_s``: the ``run`` loop (:class:`sim.loop.closed_loop.ClosedLoop` stepped as
  :func:`sim.loop.closed_loop.run_episode` steps it) over the same steps (the environment ends the
  episode when the ego has crossed the junction; the run is stopped there), wall time from
  the reset's return to the end of ``finish()``;
- ``env_over_run`` = env / run steps per second (1 = no overhead);
- ``env_overhead_ms_per_step``: the environment's wall time per step beyond its own loop's
  stages (the observation, reward, TTC cost, ``info``, the final ``finish``);
  ``run_finish_and_rest_ms_per_step``: the same for the run (its ``finish``);
- ``env_loop_ms_per_step`` vs ``run_loop_ms_per_step``: the loops' stages per step; the
  loop inside the environment also computes the observation's scores (TE, MI, FPE_z) every
  step, which an ungated run does not.

The fastest of ``repeats`` counts for each: the load of a shared machine only ever slows a
run down.
"""

from __future__ import annotations

import time

SCENARIO = "sumo_cross"
STAGES = ("world", "history", "predict", "detect", "plan", "record")


def _run_once(spec, seed: int, steps: int) -> tuple[float, float, int]:
    """``(wall seconds, seconds of the loop's stages, steps)`` of the ``run`` loop's first
    ``steps`` steps and its ``finish``."""
    from sim.experiments.spec import build_components
    from sim.loop.closed_loop import ClosedLoop
    from sim.loop.config import LoopConfig

    parts = build_components(spec, need_calibration=False)
    loop = ClosedLoop(
        spec.scenario_at(0.0),
        seed,
        "ungated",
        parts.predictor,
        parts.detector,
        config=LoopConfig(tracking=True),
    )
    try:
        loop.reset()
        tic = time.perf_counter()
        n = 0
        while not loop.done and n < steps:
            loop.step()
            n += 1
        loop.finish()
        wall = time.perf_counter() - tic
    finally:
        loop.close()
    return wall, sum(loop.timings[k] for k in STAGES), n


def _env_once(env, seed: int) -> tuple[float, float, int]:
    """``(wall seconds, seconds of the env's loop stages, steps)`` of one env episode."""
    import numpy as np

    _, info = env.reset(seed=seed)
    loop = env.unwrapped.loop
    before = sum(loop.timings[k] for k in STAGES)  # the steps inside reset (ego insertion)
    steps, done = 0, False
    tic = time.perf_counter()
    while not done:
        action = np.array([info["plan_accel_mps2"]], np.float64)
        _, _, term, trunc, info = env.step(action)
        steps += 1
        done = term or trunc
    wall = time.perf_counter() - tic
    return wall, sum(loop.timings[k] for k in STAGES) - before, steps


def run(quick: bool = False) -> dict:
    import gymnasium as gym
    import numpy as np

    import sim  # noqa: F401  (registers the environments)
    from sim.experiments.spec import RunSpec

    duration_s, repeats, seeds = (10.0, 1, (0,)) if quick else (30.0, 3, (0, 1, 2, 3))
    episode = {"warmup_s": 20.0, "duration_s": duration_s}
    spec = RunSpec(SCENARIO, overrides=episode)
    env = gym.make("predguard/Intersection-v0", scenario=SCENARIO, episode=episode)
    runs, envs = [], []
    try:
        for _ in range(repeats):  # one repeat: every seed, env then run, summed
            e_tot, r_tot = np.zeros(3), np.zeros(3)
            for seed in seeds:
                e = _env_once(env, seed)
                env.unwrapped.close()  # frees the process's one SUMO world for the run
                e_tot += e
                r_tot += _run_once(spec, seed, e[2])
            envs.append(tuple(e_tot))
            runs.append(tuple(r_tot))
    finally:
        env.close()
    run_wall, run_s, run_steps = min(runs)
    env_wall, env_loop, env_steps = min(envs)
    run_sps, env_sps = run_steps / run_wall, env_steps / env_wall
    return {
        "scenario": SCENARIO,
        "episode_s": duration_s,
        "repeats": repeats,
        "seeds": len(seeds),
        "run_steps": int(run_steps),
        "env_steps": int(env_steps),
        "run_steps_per_s": round(run_sps, 1),
        "env_steps_per_s": round(env_sps, 1),
        "env_over_run": round(env_sps / run_sps, 3),
        "run_loop_ms_per_step": round(1e3 * run_s / run_steps, 3),
        "run_finish_and_rest_ms_per_step": round(1e3 * (run_wall - run_s) / run_steps, 3),
        "env_loop_ms_per_step": round(1e3 * env_loop / env_steps, 3),
        "env_overhead_ms_per_step": round(1e3 * (env_wall - env_loop) / env_steps, 3),
    }
