"""The registered environments on short real episodes: the gymnasium checker, determinism,
a vector env with worker processes, the gate wrapper against the built-in gating, recording."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim  # noqa: F401  (registers the environments)
from sim.envs.wrappers import GateWrapper, RecordRerun
from sim.errors import SimError

SUMO_ID, HIGHWAY_ID = "predguard/Intersection-v0", "predguard/HighwayIntersection-v0"
SHORT = {"warmup_s": 10.0, "duration_s": 5.0}


def make(env_id: str = SUMO_ID, **kwargs) -> gym.Env:
    kwargs.setdefault("episode", SHORT)
    return gym.make(env_id, **kwargs)


def rollout(env: gym.Env, seed: int, accel=None) -> tuple[list, list, list]:
    """Observations, rewards and infos of one episode; ``accel(step) -> m/s^2`` (default:
    the loop's plan)."""
    obs, info = env.reset(seed=seed)
    observations, rewards, infos = [obs], [], [info]
    done, k = False, 0
    while not done:
        a = info["plan_accel_mps2"] if accel is None else accel(k)
        obs, r, term, trunc, info = env.step(np.array([a], np.float32))
        observations.append(obs)
        rewards.append(r)
        infos.append(info)
        done, k = term or trunc, k + 1
    return observations, rewards, infos


@pytest.mark.filterwarnings("ignore:.*symmetric and normalized space")  # the box is m/s^2
@pytest.mark.parametrize("env_id", [SUMO_ID, HIGHWAY_ID])
def test_check_env_passes(env_id):
    # the checker resets several times; a short warm-up keeps highway-env's resets cheap
    env = make(env_id, episode={"warmup_s": 3.0, "duration_s": 3.0})
    try:
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()


def test_same_seed_same_trajectory_and_episode_end():
    env = make()
    try:
        a = rollout(env, 4, accel=lambda k: 1.0 if k % 10 < 5 else -2.0)
        b = rollout(env, 4, accel=lambda k: 1.0 if k % 10 < 5 else -2.0)
        c = rollout(env, 5, accel=lambda k: 1.0 if k % 10 < 5 else -2.0)
    finally:
        env.close()
    obs_a, rew_a, info_a = a
    assert len(obs_a) == len(b[0]) == 51  # 5 s of 0.1 s steps: truncated at the time limit
    for x, y in zip(obs_a, b[0], strict=True):
        for key in x:
            np.testing.assert_array_equal(x[key], y[key], err_msg=key)
    assert rew_a == b[1]
    pairs = zip(obs_a[:10], c[0][:10], strict=True)  # another seed: other traffic
    assert any(not np.array_equal(x["agents"], y["agents"]) for x, y in pairs)
    last = info_a[-1]
    assert "episode_metrics" in last and last["episode_metrics"]["steps"] == 50
    assert all("episode_metrics" not in i for i in info_a[:-1])
    # the commands were applied: the ego speeds up and slows down with them
    speeds = np.array([i["speed_mps"] for i in info_a[1:]])
    assert speeds[4] - speeds[0] == pytest.approx(0.4, abs=0.05)
    assert speeds[9] - speeds[5] == pytest.approx(-0.8, abs=0.05)
    # reward: progress per step at the cruise speed minus comfort terms, finite
    assert all(math.isfinite(r) for r in rew_a) and 0.5 < np.mean(rew_a) < 1.2
    assert {i["cost"] for i in info_a[1:]} <= {0.0, 1.0, 2.0}


def test_async_vector_env_with_two_workers_matches_a_single_env():
    venv = gym.vector.AsyncVectorEnv([lambda: make(), lambda: make()])
    try:
        obs, _ = venv.reset(seed=[7, 8])
        assert obs["agents"].shape == (2, 8, 23)
        steps = [obs]
        for _ in range(12):
            obs, rew, term, trunc, info = venv.step(np.full((2, 1), 0.5, np.float32))
            steps.append(obs)
            assert rew.shape == (2,) and not term.any() and not trunc.any()
    finally:
        venv.close()
    env = make()
    try:
        single = [env.reset(seed=8)[0]]
        single += [env.step(np.array([0.5], np.float32))[0] for _ in range(12)]
    finally:
        env.close()
    for k in range(13):  # worker 1 ran seed 8 as the single env does
        for key in ("ego", "agents", "agent_mask"):
            np.testing.assert_array_equal(steps[k][key][1], single[k][key], err_msg=key)
    assert not np.array_equal(steps[12]["agents"][0], steps[12]["agents"][1])


@pytest.mark.parametrize("policy", ["fallback", "random:1"])
def test_gate_wrapper_fallback_drives_as_run_fallback(policy):
    """GateWrapper(policy="fallback") (or a random gate that always fires) replaces every
    action with the fallback planner's command, so the episode is `run --policy ...` with the
    tracker, metric for metric."""
    from sim.experiments.spec import RunSpec, build_components
    from sim.loop.closed_loop import run_episode
    from sim.loop.config import LoopConfig

    env = GateWrapper(make(), policy=policy)
    try:
        _, _, infos = rollout(env, 2, accel=lambda k: 2.0)  # the agent floors it
    finally:
        env.close()
    steps = list(zip(infos[:-1], infos[1:], strict=True))
    assert all(i["gated"] and i["agent_accel_mps2"] == 2.0 for _, i in steps)
    assert all(i["accel_mps2"] == before["plan_accel_mps2"] for before, i in steps)
    spec = RunSpec("sumo_cross", overrides=SHORT)
    parts = build_components(spec, need_calibration=False)
    ref = run_episode(
        spec.scenario_at(0.0), 2, policy, parts.predictor, parts.detector,
        config=LoopConfig(tracking=True),
    )  # fmt: skip
    got = infos[-1]["episode_metrics"]

    assert got.keys() == ref.metrics.keys()
    for key, want in ref.metrics.items():
        if isinstance(want, float) and math.isnan(want):
            assert math.isnan(got[key]), key
        elif key.startswith("online_"):
            # the env's loop also computes the observation's scores every step; the online
            # detection's batched figures then differ in the last bits (float sums)
            assert got[key] == pytest.approx(want, rel=1e-9), key
        else:  # every safety, comfort, gate and tracking metric: exactly run's
            assert got[key] == want, key


def test_gate_wrapper_gated_replaces_only_when_the_gate_fires(tmp_path):
    """With the shipped calibration's gate threshold of TE lowered to 0.1 the gate fires on
    some steps of this short episode and not on others (23 of 50 with the straight ego); the
    fallback's command replaces the agent's action exactly on the steps whose decision was to
    fall back."""
    from predictors.registry import default_weights_root

    cal = json.loads((default_weights_root() / "calibration.json").read_text())
    cal["gate"]["thresholds"]["TE"] = 0.1
    cal["weights_hash"] = ""  # a copy outside the weights folder: nothing to tie it to
    (tmp_path / "calibration.json").write_text(json.dumps(cal))
    env = GateWrapper(make(calibration=str(tmp_path)), policy="gated:TE")
    try:
        _, _, infos = rollout(env, 1, accel=lambda k: 0.7)
    finally:
        env.close()
    gated = [i["gated"] for i in infos[1:]]
    assert 5 <= sum(gated) <= len(gated) - 5
    for before, i in zip(infos[:-1], infos[1:], strict=True):
        assert i["gated"] == before["gate"]["fallback"]
        want = before["plan_accel_mps2"] if i["gated"] else 0.7
        assert i["accel_mps2"] == pytest.approx(want)
    assert infos[-1]["episode_metrics"]["gate_fallback_fraction"] == pytest.approx(
        np.mean([i["gate"]["fallback"] for i in infos]), abs=0.03
    )
    assert len(gated) == 50


def test_ungated_env_applies_the_action_and_bad_actions_are_refused():
    env = make()
    try:
        _, info = env.reset(seed=3)
        _, _, _, _, info = env.step(np.array([9.0], np.float32))  # clipped into the box
        assert info["accel_mps2"] == 2.0
        with pytest.raises(SimError, match="finite"):
            env.step(np.array([np.nan], np.float32))
    finally:
        env.close()
    with pytest.raises(SimError, match="unknown scores"):
        make(scores=("TE", "NOPE"))
    with pytest.raises(SimError, match="unknown policy"):
        GateWrapper(make(), policy="sometimes")


def test_record_wrapper_writes_the_run_recording(tmp_path):
    from tests.fakes.recording import read_back, verify

    env = RecordRerun(make(episode={"warmup_s": 10.0, "duration_s": 2.0}), tmp_path)
    try:
        _, _, infos = rollout(env, 2)
    finally:
        env.close()
    (path,) = env.paths
    assert path.name == "episode-0000-seed2.rrd" and path.exists()
    result = verify(path)
    assert result.returncode == 0, result.stderr
    data = read_back(path)
    assert data["/map/lanes"]["static_rows"] == 1
    assert len(set(data["/world/agents"]["times"])) == len(infos)  # every loop step
    assert data["/__properties/run"]["static_rows"] == 1  # the run's provenance
