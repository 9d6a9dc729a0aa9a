"""Tests of ``predguard collect`` on the real SUMO world: shards, manifest, resume, failures."""

from __future__ import annotations

import json
import re
from pathlib import Path

import libsumo
import numpy as np

from predictors.base import KINDS, MANEUVERS
from predictors.data.dataset import load_dataset
from scenarios.loader import load_scenario, preset_path
from sim.cli.app import main
from sim.experiments.collect import collect
from sim.worlds.sumo.world import SumoWorld

FAILING_SEED = 41


class FaultySumoWorld(SumoWorld):
    """The real SUMO world, which makes a genuine SUMO call fail mid-episode on one seed."""

    def reset(self, seed: int):
        self._fail_after = 30 if seed == FAILING_SEED else None
        return super().reset(seed)

    def _advance(self) -> None:
        if self._fail_after is not None:
            self._fail_after -= 1
            if self._fail_after == 0:  # libsumo raises; SumoWorld.step turns it into SimError
                libsumo.vehicle.setSpeed("no-such-vehicle", 1.0)
        super()._advance()


def faulty_world(scenario):
    return FaultySumoWorld(scenario)


def short_scenario_file(tmp_path: Path) -> Path:
    """The sumo_cross preset with a short warm-up and duration."""
    text = preset_path("sumo_cross").read_text()
    text, n_warmup = re.subn(r"(?m)^warmup_s = [0-9.]+", "warmup_s = 20.0", text)
    text, n_duration = re.subn(r"(?m)^duration_s = [0-9.]+", "duration_s = 12.0", text)
    assert n_warmup == n_duration == 1  # the preset's own values, whatever they are
    path = tmp_path / "short.toml"
    path.write_text(text)
    return path


def check_counts(out: Path) -> dict:
    windows, manifest = load_dataset(out, verify_hash=True)
    t = windows.target
    assert manifest["num_samples"] == int(t.sum()) > 0
    assert manifest["num_scenes"] == windows.num_scenes
    for i, m in enumerate(MANEUVERS):
        assert manifest["per_class"][m] == int(np.sum(t & (windows.label == i)))
    for i, k in enumerate(KINDS):
        assert manifest["per_kind"][k] == int(np.sum(t & (windows.kind == i)))
    # targets have a full future and a label; padding is never a target
    assert np.all(windows.future_valid[t]) and np.all(windows.label[t] >= 0)
    assert not np.any(t & ~windows.agent_mask)
    assert np.all(windows.valid[windows.agent_mask][:, -1])
    return manifest


def test_collect_cli_writes_loadable_shards_and_resumes(tmp_path: Path, capsys) -> None:
    scenario = short_scenario_file(tmp_path)
    out = tmp_path / "data"
    args = ["collect", str(scenario), "--episodes", "2", "--workers", "2", "--seed", "5"]
    args += ["--shift", "0.5", "--shift-axes", "behavior,sensing", "--out", str(out), "--quiet"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "per class:" in printed and "agreement" in printed
    manifest = check_counts(out)
    assert [s["file"] for s in manifest["shards"]] == ["episode_00000.npz", "episode_00001.npz"]
    assert manifest["episode_seeds"] == {"0": 5, "1": 6}
    assert manifest["shift_level"] == 0.5
    assert manifest["shift_axes"] == ["behavior", "sensing"]
    assert manifest["scenario"]["sensing"]["latency_steps"] > 0  # the shifted, resolved one
    assert manifest["failed"] == []
    prov = manifest["provenance"]
    assert set(prov["versions"]) >= {"predguard", "numpy", "highway-env", "libsumo"}
    assert prov["inference"] == "none" and prov["weights_sha256"] == {}
    assert len(prov["scenario_sha256"]) == 64

    # resume: finished episode 0 is kept as it is; episode 1 lost its sidecar (a kill between
    # the shard and its sidecar) so it runs again, and so does the new episode 2
    (out / "episode_00001.json").unlink()
    before = {p.name: p.stat().st_mtime_ns for p in out.glob("episode_*.npz")}
    args[args.index("--episodes") + 1] = "3"
    assert main(args) == 0
    after = {p.name: p.stat().st_mtime_ns for p in out.glob("episode_*.npz")}
    assert set(after) == set(before) | {"episode_00002.npz"}
    assert after["episode_00000.npz"] == before["episode_00000.npz"]
    assert (out / "episode_00001.json").is_file()  # episode 1 ran again
    manifest = check_counts(out)
    assert manifest["num_episodes"] == 3

    # a different seed in the same directory is refused with one line
    args[args.index("--seed") + 1] = "6"
    assert main(args) == 2
    assert "different base_seed" in capsys.readouterr().err


def test_failing_episode_is_recorded_and_the_rest_goes_on(tmp_path: Path) -> None:
    scenario = load_scenario(short_scenario_file(tmp_path))
    out = tmp_path / "data"
    seed = FAILING_SEED - 1  # episode 1 fails
    manifest = collect(
        scenario, out, episodes=3, seed=seed, workers=1, world_factory=faulty_world, progress=False
    )
    assert [f["episode"] for f in manifest["failed"]] == [1]
    assert manifest["failed"][0]["seed"] == FAILING_SEED
    assert (
        "SUMO:" in manifest["failed"][0]["error"]
        and "no-such-vehicle" in manifest["failed"][0]["error"]
    )
    # the same worker rebuilt its world and finished the others
    assert [s["episode"] for s in manifest["shards"]] == [0, 2]
    check_counts(out)
    saved = json.loads((out / "manifest.json").read_text())
    assert saved["failed"] == manifest["failed"]


class ObservedLog:
    """A step sink that keeps every step's time and observed snapshot."""

    def __init__(self) -> None:
        self.steps: list = []

    def begin(self, road_map, dt_s: float) -> None:
        self.steps = []

    def step(self, truth, observed) -> None:
        self.steps.append((truth.t_s, observed))


def test_collect_rollout_is_the_loop_with_the_same_draws(tmp_path: Path) -> None:
    """`collect --no-tracking` and `run --no-tracking` (with a predictor) driven by the same
    ego driver see the same traffic and the same observation noise, dropout and latency: one
    driver, one seed rule. The collection is the raw-detection one of before the tracker: the
    window cutter as the loop's step sink (the old code path) cuts the same windows."""
    from scenarios.loader import load_scenario as load
    from sim.experiments.collect_episode import WindowCutter
    from sim.loop.closed_loop import run_episode
    from sim.loop.config import LoopConfig
    from sim.planning.speed_keeper import SpeedKeeper
    from tests.fakes.sim import ConstantVelocityPredictor

    path = short_scenario_file(tmp_path)
    scenario = load(path, shift_level=0.6, shift_axes=("sensing", "behavior"))
    assert scenario.sensing.pos_noise_std_m > 0 and scenario.sensing.dropout_prob > 0
    seed = 7
    manifest = collect(
        scenario, tmp_path / "data", episodes=1, seed=seed, progress=False, tracking=False
    )
    assert manifest["failed"] == []
    assert manifest["tracking"] is False and manifest["tracker"] is None
    collected, _ = load_dataset(tmp_path / "data")
    assert collected.ids.max() < 1_000_000  # world ids, not track ids

    def loop(predictor, sink):
        driver = SpeedKeeper(scenario.ego.target_speed_mps, scenario.behavior)
        cfg = LoopConfig(
            stop_when_ego_gone=False, online_detection=predictor is not None, tracking=False
        )
        return run_episode(
            scenario, seed, "ungated", predictor, config=cfg, controller=driver, sink=sink
        )

    cutter = WindowCutter(stride_s=1.0)
    loop(ConstantVelocityPredictor(), cutter)
    ran, _ = cutter.windows(episode=0)
    assert ran is not None and ran.num_scenes == collected.num_scenes > 3
    mask = collected.agent_mask
    np.testing.assert_array_equal(ran.agent_mask, mask)
    for name in ("hist", "valid", "ids", "future", "future_valid", "label", "target"):
        np.testing.assert_array_equal(getattr(ran, name), getattr(collected, name), err_msg=name)

    # every step's observation, not only the 2 Hz frames: with and without a predictor
    with_pred, without = ObservedLog(), ObservedLog()
    loop(ConstantVelocityPredictor(), with_pred)
    loop(None, without)
    assert len(with_pred.steps) == len(without.steps) > 100
    for (t_a, a), (t_b, b) in zip(with_pred.steps, without.steps, strict=True):
        assert t_a == t_b and a.t_s == b.t_s
        np.testing.assert_array_equal(a.ids, b.ids)
        np.testing.assert_array_equal(a.xy, b.xy)
        np.testing.assert_array_equal(a.heading, b.heading)
    assert any(a.t_s < t for t, a in with_pred.steps)  # latency: the observation lags
