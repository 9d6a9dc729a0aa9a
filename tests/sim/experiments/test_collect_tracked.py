"""``predguard collect`` with the tracker (the default): histories are the tracks the closed
loop's predictor sees, futures and labels the ground truth of the world agent each track
followed; a collection's tracking setting cannot be mixed on resume."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from predictors.base import FRAME_DT_S, TF
from predictors.data.dataset import load_dataset
from scenarios.loader import load_scenario
from sim.cli.app import main
from sim.experiments.collect import collect
from sim.perception.tracker import TRACK_ID_BASE, TrackerConfig
from tests.sim.experiments.test_collect import check_counts, short_scenario_file


def _loop_views(scenario, seed: int) -> dict[int, tuple]:
    """Per step: (truth, observed, truth_ids) of the loop as ``collect`` drives it, stepped
    here on its own (SpeedKeeper ego, no predictor, the tracker on)."""
    from sim.loop.closed_loop import ClosedLoop
    from sim.loop.config import LoopConfig
    from sim.planning.speed_keeper import SpeedKeeper

    driver = SpeedKeeper(scenario.ego.target_speed_mps, scenario.behavior)
    cfg = LoopConfig(stop_when_ego_gone=False, online_detection=False, tracking=True)
    loop = ClosedLoop(scenario, seed, "ungated", None, config=cfg, controller=driver)
    views = {}
    view = loop.reset()
    while True:
        views[round(view.t_s / loop.dt_s)] = (view.truth, view.observed, view.truth_ids)
        if loop.done:
            break
        view = loop.step()
    loop.finish()
    return views


def _row(snap, aid: int) -> int:
    hit = np.flatnonzero(snap.ids == aid)
    assert hit.size == 1, f"id {aid} appears {hit.size} times"
    return int(hit[0])


def test_tracked_histories_are_the_tracks_and_futures_the_truth(tmp_path: Path) -> None:
    scenario = load_scenario(short_scenario_file(tmp_path))
    seed = 11
    manifest = collect(scenario, tmp_path / "data", episodes=1, seed=seed, progress=False)
    assert manifest["failed"] == []
    assert manifest["tracking"] is True
    assert manifest["tracker"] == asdict(TrackerConfig.for_sensing(scenario.sensing))
    check_counts(tmp_path / "data")
    windows, _ = load_dataset(tmp_path / "data")

    views = _loop_views(scenario, seed)
    dt = scenario.episode.step_s
    fs = round(FRAME_DT_S / dt)
    pos_err, speed_err, checked = [], [], 0
    for s in range(windows.num_scenes):
        step = round(float(windows.t_s[s]) / dt)
        truth, observed, truth_ids = views[step]
        for j in np.flatnonzero(windows.target[s]):
            tid = int(windows.ids[s, j])
            assert tid >= TRACK_ID_BASE  # a track, not a world agent
            r = _row(observed, tid)
            # the history's last frame is the track's state as the predictor saw it
            np.testing.assert_allclose(windows.hist[s, j, -1, :2], observed.xy[r], atol=1e-4)
            world = int(truth_ids[r])
            # the future is the ground truth of the world agent the track followed
            for k in range(TF):
                later = views[step + (k + 1) * fs][0]
                np.testing.assert_array_equal(
                    windows.future[s, j, k], later.xy[_row(later, world)].astype(np.float32)
                )
            w = _row(truth, world)
            pos_err.append(np.hypot(*(windows.hist[s, j, -1, :2] - truth.xy[w])))
            speed_err.append(abs(float(windows.hist[s, j, -1, 3]) - float(truth.speed[w])))
            checked += 1
    assert checked > 50
    pos_err, speed_err = np.asarray(pos_err), np.asarray(speed_err)
    # tracker-sized: below the detections' 0.1 m noise on average, never zero (not the truth)
    sigma = scenario.sensing.pos_noise_std_m
    assert sigma == 0.1
    assert 0.01 < np.median(pos_err) < sigma and np.percentile(pos_err, 95) < 3 * sigma
    assert np.all(pos_err > 0)
    # a track's speed is filtered (raw detections report the true speed at level 0)
    assert 0.01 < np.median(speed_err) < 0.5


def test_tracking_and_raw_cannot_share_a_directory(tmp_path: Path, capsys) -> None:
    path = short_scenario_file(tmp_path)
    out = tmp_path / "data"
    args = ["collect", str(path), "--episodes", "1", "--seed", "3", "--out", str(out), "--quiet"]
    assert main([*args, "--no-tracking"]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["tracking"] is False
    capsys.readouterr()
    # resuming the raw collection with the tracker on (the default) is refused in one line
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "different tracking" in err and len(err.splitlines()) == 1
    # a collection from before the tracker (no `tracking` key) is a raw one: it resumes raw
    del manifest["tracking"], manifest["tracker"]
    (out / "manifest.json").write_text(json.dumps(manifest))
    assert main([*args, "--no-tracking"]) == 0
    assert main(args) == 2
