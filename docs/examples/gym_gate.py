"""An IDM-like agent on the observation of predguard/Intersection-v0, with and without the gate.

The agent follows the nearest agent ahead in its lane and stops for a red or yellow signal;
it ignores crossing traffic and uncertainty. Under ``GateWrapper(env, "gated:TE")`` the
fallback planner takes over whenever the gate fires. Usage: ``python docs/examples/gym_gate.py``.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

import sim  # noqa: F401  (registers the environments)
from sim.envs.observation import EGO_FEATURES, SIGNAL_STATES, ObservationLayout
from sim.envs.wrappers import GateWrapper

COLS = {name: i for i, name in enumerate(ObservationLayout().agent_features)}
EGO = {name: i for i, name in enumerate(EGO_FEATURES)}
STOP = [SIGNAL_STATES.index(s) for s in ("y", "r", "u")]


def idm(obs: dict) -> float:
    """Intelligent Driver Model acceleration (m/s^2) towards the target speed."""
    a_max, b, t_gap, s0 = 2.0, 3.0, 1.5, 2.0
    v, v0 = obs["ego"][EGO["speed_mps"]], obs["ego"][EGO["target_speed_mps"]]
    gaps = [(math.inf, 0.0)]  # (gap m, closing speed m/s)
    for row, present in zip(obs["agents"], obs["agent_mask"], strict=True):
        ahead = row[COLS["x_m"]] > 0 and abs(row[COLS["y_m"]]) < 1.8
        if present and ahead and row[COLS["cos_dh"]] > 0.7:  # a leader in the ego's lane
            gap = row[COLS["x_m"]] - 0.5 * row[COLS["length_m"]] - 2.5  # bumper to bumper
            gaps.append((gap, -row[COLS["vx_mps"]]))
    stop_m = obs["ego"][EGO["stop_line_m"]]
    if obs["signal"][STOP].any() and stop_m > 0:
        gaps.append((stop_m, v))  # the stop line as a standing leader
    gap, dv = min(gaps)
    s_star = s0 + v * t_gap + v * dv / (2 * math.sqrt(a_max * b))
    return a_max * (1 - (v / v0) ** 4 - (s_star / max(gap, 0.1)) ** 2)


def episode(env: gym.Env, seed: int) -> dict:
    obs, _ = env.reset(seed=seed)
    ret = cost = 0.0
    gated = steps = 0
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(np.array([idm(obs)], np.float32))
        ret, cost, steps = ret + r, cost + info["cost"], steps + 1
        gated += info.get("gated", False)
        done = term or trunc
    m = info["episode_metrics"]
    return {"return": ret, "cost": cost, "collision": m["collision"], "crossed": m["crossed"],
            "gated": gated / steps, "steps": steps}  # fmt: skip


def main() -> None:
    seeds = range(4)
    for level in (0.0, 1.0):
        for gate in ("none", "gated:TE"):
            env = gym.make("predguard/Intersection-v0", scenario="sumo_cross", shift=level)
            if gate != "none":
                env = GateWrapper(env, policy=gate)
            rows = [episode(env, s) for s in seeds]
            env.close()
            mean = {k: np.mean([r[k] for r in rows]) for k in rows[0]}
            print(
                f"shift {level:.1f}  gate {gate:<8}  return {mean['return']:7.1f}  "
                f"cost {mean['cost']:5.1f}  collisions {sum(r['collision'] for r in rows)}/"
                f"{len(rows)}  crossed {sum(r['crossed'] for r in rows)}/{len(rows)}  "
                f"gated {mean['gated']:.2f}  steps {mean['steps']:.0f}"
            )


if __name__ == "__main__":
    main()
