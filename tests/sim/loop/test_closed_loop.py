"""The closed loop on short real SUMO episodes: determinism, faults, SSM agreement, CLI."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from detectors.calibration import Calibration
from detectors.detector import FailureDetector
from scenarios.loader import load_scenario
from scenarios.spec import Turn
from sim.cli.app import main
from sim.errors import SimError
from sim.loop.closed_loop import run_episode
from sim.loop.config import LoopConfig
from sim.metrics.episode import EpisodeMetrics
from sim.planning.planner import PlannerConfig, nominal_planner
from sim.types import GateDecision
from tests.fakes.sim import ConstantVelocityPredictor, short

TTC_TOL_S = 0.05  # minTTC, every SUMO type: same formulas, same lane geometry (sim/metrics/ssm.py)
PET_TOL_S = 0.01  # PET: SUMO's output is rounded to 0.01 s; entry/exit interpolated alike
SSM_SEEDS = tuple(range(7))  # the preset's 120 s episodes; 6: COLLISION type; 4: see below
MAX_OUTSIDE_RADIUS = 1  # seeds 0-6: seed 4 car_S_left.1, SUMO's minimum > 70 m from the centre
# a foe crossing the second part of the ego's split left turn: SUMO puts the foe's entry
# 0.75 m further on than MSLink's crossing rule gives (docs/ssm_agreement.md); ours is earlier
MAX_SPLIT_LEFT_FOE = 1  # seeds 0-6: seed 4 car_W_straight.3 PET (ours 1.66 s, SUMO 1.77 s)
SPLIT_LEFT_PET_BOUND_S = 0.15


def cal():
    return Calibration(thresholds={"TE": 0.9, "NMaP": -0.7}, rate=0.05, num_samples=0)


def test_same_seed_same_metrics():
    sc = short()
    a = run_episode(sc, 2, "gated:TE", ConstantVelocityPredictor(), FailureDetector(), cal())
    b = run_episode(sc, 2, "gated:TE", ConstantVelocityPredictor(), FailureDetector(), cal())
    assert a.steps > 30
    same = {k: (v, b.metrics[k]) for k, v in a.metrics.items()}
    for k, (x, y) in same.items():
        assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), k
    assert set(a.timings_s) >= {"world", "history", "predict", "detect", "plan", "record"}
    # one decision log: one entry per step with an ego, the metrics computed from it
    times = [t for t, _ in a.decisions]
    assert 0 < len(times) <= a.steps + 1 and times == sorted(times)
    assert a.metrics["gate_fallback_fraction"] == pytest.approx(a.decisions.fallback().mean())
    assert [d for _, d in a.decisions] == [d for _, d in b.decisions]


class FlakyPredictor(ConstantVelocityPredictor):
    """Every 10th call returns NaN trajectories, every 15th raises."""

    def __init__(self):
        super().__init__()
        self.calls = 0

    def predict(self, inp):
        self.calls += 1
        if self.calls % 15 == 0:
            raise RuntimeError("boom")
        pred = super().predict(inp)
        if self.calls % 10 == 0:
            pred.traj[...] = np.nan
        return pred


def test_faults_force_fallback_and_the_run_goes_on():
    res = run_episode(
        short(),
        1,
        "gated:TE",
        FlakyPredictor(),
        FailureDetector(),
        cal(),
        config=LoopConfig(hold_s=0.0),
    )
    assert res.metrics["faults"] > 0
    assert res.metrics["gate_faults"] == res.metrics["faults"]
    assert res.metrics["gate_fallback_fraction"] > 0
    assert any("predictor fault" in text for _, _, text in res.events)
    assert res.steps >= 59


def _ssm_episode(seed: int, out):
    from sim.worlds.sumo.world import SumoWorld

    sc = load_scenario("scenarios/presets/sumo_cross.toml", shift_level=0.0)
    # the permissive left (not the preset's straight ego): it crosses the oncoming traffic,
    # so both kinds of SSM conflict, following and crossing, are compared
    sc = sc.model_copy(update={"ego": sc.ego.model_copy(update={"turn": Turn.LEFT})})
    world = SumoWorld(sc, ssm_output=out)
    snap = world.reset(seed)
    # without the crossing rules: the comparison needs close encounters, which the rules
    # avoid (with SPaT and the red holds, 2 crossing conflicts and 1 PET on these 7 seeds,
    # none on seeds 7-10; 2026-12-17)
    cfg = PlannerConfig(target_speed_mps=sc.ego.target_speed_mps, crossing_rules=False)
    planner = nominal_planner(cfg)
    metrics = EpisodeMetrics(world.road_map, world.dt_s)
    metrics.update(snap)
    while not world.done:
        snap = world.step(planner.plan(snap, world.road_map, None, GateDecision(False)).accel_mps2)
        metrics.decisions.append(snap.t_s, GateDecision(False))
        metrics.update(snap)
    ids = world.sumo_ids
    world.close()
    metrics.finish()
    return {e.foe_id: e for e in metrics.encounters}, ids, world.dt_s


def _value(node) -> float | None:
    v = None if node is None else node.get("value")
    return None if v in (None, "NA") else float(v)


def test_ssm_agrees_with_sumo(tmp_path):
    """Every conflict SUMO's SSM device reports on seeds SSM_SEEDS: our minimum TTC (all
    types: following, crossing, merging, collision) within TTC_TOL_S and PET within PET_TOL_S
    (docs/ssm_agreement.md: definitions, tolerances, measured figures), on the preset's own
    episode length. Two exclusions, counted and bounded, never skipped silently: a foe SUMO
    tracks while it is beyond the ground-truth radius (70 m from the centre), where we have
    no row at SUMO's minimum (ours, over fewer steps, must not be below SUMO's); and a PET
    of a foe crossing the second part of the ego's split left turn, where SUMO's foe entry
    lies 0.75 m further on (ours must be below SUMO's, within SPLIT_LEFT_PET_BOUND_S)."""
    counts = {"follow": 0, "cross": 0, "collision": 0, "pet": 0, "outside": 0, "split": 0}
    for seed in SSM_SEEDS:
        out = tmp_path / f"ssm_{seed}.xml"
        ours, ids, dt = _ssm_episode(seed, out)
        for conflict in ET.parse(out).getroot().findall("conflict"):
            foe = conflict.get("foe")
            enc = ours[ids[foe]]
            where = (seed, foe)
            ttc_node = conflict.find("minTTC")
            ttc = _value(ttc_node)
            if ttc is not None:
                kind = int(ttc_node.get("type"))
                # our snapshot at t + dt holds the state SUMO's device saw at t
                seen = np.isclose(enc.t, float(ttc_node.get("time")) + dt).any()
                if not seen:
                    assert enc.min_ttc >= ttc - TTC_TOL_S, (*where, enc.min_ttc, ttc)
                    counts["outside"] += 1
                    continue
                assert abs(enc.min_ttc - ttc) <= TTC_TOL_S, (*where, kind, enc.min_ttc, ttc)
                key = {2: "follow", 3: "follow", 111: "collision"}.get(kind, "cross")
                counts[key] += 1
            pet = _value(conflict.find("PET"))
            if pet is not None:
                if abs(enc.min_pet - pet) > PET_TOL_S:
                    assert pet - SPLIT_LEFT_PET_BOUND_S <= enc.min_pet < pet, (*where, enc.min_pet)
                    counts["split"] += 1
                    continue
                counts["pet"] += 1
    # measured on these seeds (120 s): 16 following, 4 crossing/merging, 3 PET; the
    # collision they held (its TTC of 0 matched SUMO's) is gone since the planners keep 2 s
    # of time to collision (2026-12-17)
    assert counts["follow"] >= 10 and counts["cross"] >= 3, counts
    assert counts["pet"] >= 2, counts
    assert counts["outside"] <= MAX_OUTSIDE_RADIUS, counts
    assert counts["split"] <= MAX_SPLIT_LEFT_FOE, counts


def run_properties(path) -> dict:
    """The recording's static ``run`` properties, name -> value."""
    import rerun.chunk as rrc

    out = {}
    for chunk in rrc.RrdReader(path).store().stream().to_chunks():
        if chunk.entity_path == "/__properties/run" and chunk.is_static:
            batch = chunk.to_record_batch()
            for name in batch.schema.names:
                values = [v for v in batch.column(name).to_pylist() if v is not None]
                if values:  # one row; each value is a one-element list
                    value = values[0]
                    out[name.split(":")[-1]] = value[0] if isinstance(value, list) else value
    return out


def test_cli_run_json_and_bad_policy(capsys, tmp_path):
    rrd = tmp_path / "run.rrd"
    args = [
        "run",
        "sumo_cross",
        "--seed",
        "1",
        "--policy",
        "fallback",
        "--predictor",
        "tests.fakes.sim:ConstantVelocityPredictor",
        "--json",
        "--predict-every",
        "5",
        "--record",
        str(rrd),
    ]
    # a full 60 s episode would be slow: the run command takes the preset as is, so use
    # `--predict-every` to keep it light and check the JSON contract
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["policy"] == "fallback" and out["seed"] == 1 and out["duration_s"] > 0
    assert {"collision", "min_ttc_s", "time_to_cross_s", "gate_fallback_fraction"} <= set(out)
    # provenance: the fake predictor does not say how it infers; it has no weights
    prov = out["provenance"]
    assert out["inference"] == prov["inference"] == "unknown"
    assert prov["weights_sha256"] == {} and prov["calibration_sha256"] is None
    assert len(prov["scenario_sha256"]) == 64 and prov["versions"]["numpy"] == np.__version__
    # ... and the recording carries the same record in its static properties
    props = run_properties(rrd)
    assert props["inference"] == "unknown"
    assert json.loads(props["provenance"]) == prov
    assert main(["run", "sumo_cross", "--policy", "gated:NOPE"]) == 2
    assert "valid policies" in capsys.readouterr().err


def test_closed_loop_recording_verifies_and_reads_back(tmp_path):
    """A short real run recorded with RerunRecorder: `rerun rrd verify` accepts it, and the
    file holds the map once, one frame per loop step on sim_time, scores and gate states."""
    from sim.recording.rerun_recorder import RerunRecorder
    from tests.fakes.recording import column, read_back, verify

    path = tmp_path / "loop.rrd"
    rec = RerunRecorder(path)
    res = run_episode(
        short(duration_s=3.0),
        2,
        "gated:TE",
        ConstantVelocityPredictor(),
        FailureDetector(),
        cal(),
        rec,
    )
    frames = res.steps + 1  # the loop logs the reset snapshot and every step after it
    result = verify(path)
    assert result.returncode == 0, result.stderr
    data = read_back(path)
    for static in ("/map/lanes", "/map/ego_route", "/map/conflict_zones", "/meta"):
        assert data[static]["static_rows"] == 1, static
        assert data[static]["times"] == [], static
    times = sorted(set(data["/world/agents"]["times"]))
    assert len(times) == frames > 20
    assert np.allclose(np.diff(times), 0.1e9)  # sim_time in ns, one 0.1 s step apart
    gate = [v[0] for v in column(data["/gate/fallback"], "Scalars:scalars")]
    assert len(gate) == frames and set(gate) <= {0.0, 1.0}
    fraction = float(np.mean(gate))
    assert fraction == pytest.approx(res.metrics["gate_fallback_fraction"], abs=1.0 / frames)
    for name in ("TE", "DE", "MI", "NMaP"):
        assert len(column(data[f"/scores/{name}/value"], "Scalars:scalars")) == frames, name
    thr = [v[0] for v in column(data["/scores/TE/threshold"], "Scalars:scalars")]
    assert thr and thr[0] == pytest.approx(0.9)
    ttc = [v[0] for v in column(data["/ego/min_ttc_s"], "Scalars:scalars")]
    assert len(ttc) == frames and all(0.0 <= x <= 10.0 for x in ttc)
    assert data["/pred/mean"]["times"]  # predictions drawn
    assert "/world/tracks" in data  # the tracker's tracks beside ground truth (the default)
    props = data["/__properties/run"]
    assert props["static_rows"] == 1


def test_the_stepper_equals_run_episode_and_takes_an_external_command():
    """ClosedLoop driven step by step with the plan's own command gives run_episode's
    metrics; a command of its own moves the ego as commanded."""
    from sim.loop.closed_loop import ClosedLoop

    sc = short(duration_s=4.0)
    ref = run_episode(sc, 3, "gated:TE", ConstantVelocityPredictor(), FailureDetector(), cal())
    loop = ClosedLoop(sc, 3, "gated:TE", ConstantVelocityPredictor(), FailureDetector(), cal())
    view = loop.reset()
    while not loop.done:
        view = loop.step(view.plan.accel_mps2)
    res = loop.finish()

    def plain(m: dict) -> dict:  # NaN as None, so that equal metrics compare equal
        return {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in m.items()}

    assert plain(res.metrics) == plain(ref.metrics)
    # a constant command of our own: the ego's speed follows it once it is in
    loop = ClosedLoop(sc, 3, "ungated", ConstantVelocityPredictor())
    view = loop.reset()
    speeds = []
    while not loop.done and len(speeds) < 25:
        view = loop.step(1.0)
        if view.truth.has_ego:
            speeds.append(float(view.truth.speed[view.truth.ego]))
    loop.finish()
    assert len(speeds) >= 10 and speeds[-1] - speeds[-10] == pytest.approx(0.9, abs=0.05)
    with pytest.raises(SimError):
        loop.step()


def test_tracking_feeds_tracks_and_reports_clear_mot_metrics():
    from sim.loop.closed_loop import ClosedLoop
    from sim.perception.tracker import TRACK_ID_BASE

    sc = short(duration_s=5.0)
    loop = ClosedLoop(
        sc, 1, "gated:TE", ConstantVelocityPredictor(), FailureDetector(), cal(),
        config=LoopConfig(tracking=True),
    )  # fmt: skip
    view = loop.reset()
    track_ids = set()
    while not loop.done:
        view = loop.step()
        if view.prediction is not None:
            track_ids |= set(view.prediction.ids.tolist())
            # every predicted row maps back to a world agent of the same step
            assert set(view.truth_ids.tolist()) <= set(view.truth.ids.tolist()) | {-1}
    m = loop.finish().metrics
    others = track_ids - {int(view.truth.ids[view.truth.ego])} if view.truth.has_ego else track_ids
    assert others and min(others) >= TRACK_ID_BASE
    assert 0.8 < m["mota"] <= 1.0 and m["id_switches"] >= 0 and 0.0 < m["track_rmse_m"] < 0.3
    assert m["online_samples"] > 0  # judged against the world agents behind the tracks


class _LatentModes:
    """Constant velocity as ten unnamed, unaligned modes (a CVAE-like output shape)."""

    name = "latent-test"

    def predict(self, inp):
        from dataclasses import replace as _replace

        base = ConstantVelocityPredictor(members=2).predict(inp)
        traj = np.repeat(base.traj[:, :, :1], 10, axis=2)  # (K, N, 10, T, 2)
        probs = np.full((2, inp.num_agents, 10), 0.1)
        return _replace(base, probs=probs, traj=traj, mode_names=None, source=self.name)


def test_unnamed_modes_run_the_loop_without_online_detection():
    res = run_episode(short(duration_s=3.0), 2, "ungated", _LatentModes())
    assert res.steps > 20 and "online_samples" not in res.metrics
    assert any("online failure detection off" in text for _, _, text in res.events)


class _NeedsMap(ConstantVelocityPredictor):
    """Records the network it was bound to (as a lane-graph predictor would load it)."""

    bound_to = None

    def for_network(self, net_file):
        bound = _NeedsMap()
        bound.bound_to = net_file
        _NeedsMap.last = bound
        return bound

    def predict(self, inp):
        assert self.bound_to is not None, "predicted before being bound to the network"
        return super().predict(inp)


def test_a_predictor_that_needs_the_map_is_bound_to_the_worlds_network():
    res = run_episode(short(duration_s=2.0), 2, "ungated", _NeedsMap())
    assert res.metrics["faults"] == 0
    assert str(_NeedsMap.last.bound_to).endswith(".net.xml")
