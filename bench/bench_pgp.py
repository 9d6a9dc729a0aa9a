"""PGP-style ensemble speed: scenes of N = 10 / 50 / 100 agents on ``sumo_cross``'s lane graph,
and the closed loop with it.

One thread (the loop's setting). The shipped weights (``predictors/weights/pgp``) when they
exist, else an untrained network of the default architecture (speed does not depend on the
weights). The scenes: vehicles placed on random lane poses of the graph (heading along the
lane, 0-12 m/s, straight 3 s histories) and one pedestrian in eight, seeded. Timed in one
interleaved loop (a load spike hits every variant alike), medians / p95 / min in ms, wall
clock, and the process's CPU time beside it (``cpu_ms``: on a loaded shared host the wall
time includes the time the process waited for a core):

- ``predict_ms[N]``: ``PGPPredictor.predict`` end to end with the defaults (K = 5 members x
  64 samples, per-member batched torch K-means into 10 modes on the positions at 1.5 s and
  3 s, 3 seeded k-means++ restarts pruned to each set's best after the first Lloyd update,
  at most 2 updates); bar at N = 50: <= 30 ms;
- ``grip_ms[N]``: the shipped GRIP+++ ensemble on the same scene (the baseline of this run),
  and ``predict_over_grip[N]`` the ratio of the medians (CPU time);
- at N = 50 also: ``sample_ms`` (the network and the sampling alone), ``cluster_ms`` (the
  per-member K-means alone), ``cluster_one_start_ms`` (one k-means++ start),
  ``unified_ms`` (the unified clustering, 50 sets of 320), ``predict_one_start_ms`` (one
  start), ``predict_restarts3_full_ms`` (the 3 restarts all iterated to the end),
  ``predict_s100_ms`` (100 samples per member, the default until 12-17 night),
  ``predict_s200_ms`` (200 samples per member), ``predict_before_ms`` (the settings before
  12-17 afternoon: 200 samples, one start, K-means on all 12 coordinates, at most 10
  updates), and ``sklearn_cluster_ms`` (scikit-learn ``KMeans`` per agent and member, the
  reference, one pass);
- ``score_jitter`` (N = 50, the same samples clustered with 8 seeds): per clustering setting
  (``one_start``, ``defaults``, ``restarts3_full``) the seed-to-seed standard deviation of the
  ``meanAPE`` and ``DE`` scores over their spread across the agents (mean over agents; 0:
  the scores do not move with the seed), and of the top mode's probability (absolute).

``loop``: one ``sumo_cross`` episode (``duration_s`` 40 s, quick: 8 s) with the predictor bound
to the scenario's network, ``ungated``, predicting every 0.1 s step, online detection off:
``loop_rtf`` (simulated over wall seconds of the loop's stages; bar >= 5), the per-stage ms
per step, the same predicting every second step (``predict_every_2_loop_rtf``,
``LoopConfig.predict_every = 2``), with one K-means start (``one_start_loop_rtf``), with 100
samples per member (``s100_loop_rtf``, the default until 12-17 night), and the
same episode with the kinematic predictor in the same run (``kinematic_loop_rtf``); beside
each, ``*loop_cpu_rtf``: simulated seconds per CPU second
of the loop (``bench_loop.cpu_rtf``: the 20-40 s stretch of the episode, so the time spent
waiting for a core on a loaded host does not count; full mode only).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from bench.single_thread import one_torch_thread
from predictors.base import KINDS, TH, PredictionInput

N_AGENTS = (10, 50, 100)
SCENARIO = "sumo_cross"
STAGES = ("world", "history", "predict", "detect", "plan", "record")
ONE_START = {"n_init": 1, "prune_after": None}
RESTARTS3_FULL = {"n_init": 3, "prune_after": None}
JITTER_SEEDS = 8


def _stats(ms: list[float]) -> dict:
    a = np.asarray(ms)
    return {
        "median": float(np.median(a)),
        "p95": float(np.percentile(a, 95)),
        "min": float(a.min()),
    }


def _predictor():
    from predictors.pgp.checkpoint import load_predictor
    from predictors.pgp.model import PGPConfig, PGPNet
    from predictors.pgp.predictor import PGPPredictor
    from predictors.registry import default_weights_root
    from scenarios.loader import load_scenario
    from sim.worlds.sumo.netgen import build_network

    net_file = build_network(load_scenario(SCENARIO).network)
    shipped = default_weights_root() / "pgp"
    if (shipped / "config.json").is_file():
        return load_predictor(shipped, net_file), "shipped", net_file
    return PGPPredictor(PGPNet(PGPConfig(), 5)).for_network(net_file), "untrained", net_file


def _scene(graph, n: int, seed: int = 0) -> PredictionInput:
    rng = np.random.default_rng(seed)
    n_ped = n // 8
    n_veh = n - n_ped
    flat = graph.poses.reshape(-1, 4)
    pick = rng.choice(len(flat), n_veh, replace=False)
    pose = flat[pick].astype(np.float64)
    speed = rng.uniform(0.0, 12.0, n_veh)
    heading = np.arctan2(pose[:, 3], pose[:, 2])
    t = (np.arange(TH) - (TH - 1)) * 0.5
    hist = np.zeros((n, TH, 4), np.float32)
    hist[:n_veh, :, 0] = pose[:, None, 0] + pose[:, None, 2] * speed[:, None] * t
    hist[:n_veh, :, 1] = pose[:, None, 1] + pose[:, None, 3] * speed[:, None] * t
    hist[:n_veh, :, 2] = heading[:, None]
    hist[:n_veh, :, 3] = speed[:, None]
    hist[n_veh:, :, 0] = rng.uniform(-12, 12, n_ped)[:, None]
    hist[n_veh:, :, 1] = rng.uniform(-12, 12, n_ped)[:, None]
    hist[n_veh:, :, 3] = 1.2
    kind = np.r_[np.zeros(n_veh, np.int64), np.full(n_ped, KINDS.index("pedestrian"))]
    return PredictionInput(hist, np.ones((n, TH), bool), kind, np.arange(n))


def _timing(quick: bool, pgp) -> dict:
    from predictors import registry

    reps = 5 if quick else 9
    scenes = {n: _scene(pgp.graph, n) for n in N_AGENTS}
    inp = scenes[50]
    samples, ok = pgp.sample(inp)
    fns = {f"predict_ms[{n}]": (lambda x=x: pgp.predict(x)) for n, x in scenes.items()}
    one, full = pgp.with_options(**ONE_START), pgp.with_options(**RESTARTS3_FULL)
    s100, s200 = pgp.with_options(samples=100), pgp.with_options(samples=200)
    before = pgp.with_options(samples=200, frames=None, max_iter=10, **ONE_START)
    fns |= {
        "sample_ms": lambda: pgp.sample(inp),
        "cluster_ms": lambda: pgp.cluster(samples, ok, inp.ids, unified=False),
        "cluster_one_start_ms": lambda: one.cluster(samples, ok, inp.ids, unified=False),
        "unified_ms": lambda: pgp.cluster(samples, ok, inp.ids, unified=True),
        "predict_one_start_ms": lambda: one.predict(inp),
        "predict_restarts3_full_ms": lambda: full.predict(inp),
        "predict_s100_ms": lambda: s100.predict(inp),
        "predict_s200_ms": lambda: s200.predict(inp),
        "predict_before_ms": lambda: before.predict(inp),
    }
    try:
        grip = registry.load("grip")
        fns |= {f"grip_ms[{n}]": (lambda x=x: grip.predict(x)) for n, x in scenes.items()}
    except Exception:  # no shipped GRIP weights: no baseline
        grip = None
    for fn in fns.values():
        fn()
    wall: dict[str, list[float]] = {k: [] for k in fns}
    cpu: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(reps):
        for name, fn in fns.items():
            c0, t0 = time.process_time(), time.perf_counter()
            fn()
            wall[name].append((time.perf_counter() - t0) * 1e3)
            cpu[name].append((time.process_time() - c0) * 1e3)
    res = {k: _stats(v) | {"cpu_ms": float(np.median(cpu[k]))} for k, v in wall.items()}
    sk = pgp.with_options(clustering="sklearn")
    t0 = time.perf_counter()  # scikit-learn's reference: one pass (250 KMeans fits)
    sk.cluster(samples, ok, inp.ids, unified=False)
    res["sklearn_cluster_ms"] = _stats([(time.perf_counter() - t0) * 1e3])
    res["score_jitter"] = _jitter(pgp, inp, samples, ok)
    if grip is not None:
        for n in N_AGENTS:
            ratio = res[f"predict_ms[{n}]"]["cpu_ms"] / res[f"grip_ms[{n}]"]["cpu_ms"]
            res[f"predict_over_grip[{n}]"] = round(ratio, 2)
    return res


def _jitter(pgp, inp: PredictionInput, samples: np.ndarray, ok: np.ndarray) -> dict:
    """How much the scores move with the clustering's seed (module docstring)."""
    from detectors.detector import FailureDetector

    det = FailureDetector()
    out = {}
    settings = {"one_start": ONE_START, "defaults": {}, "restarts3_full": RESTARTS3_FULL}
    for name, opts in settings.items():
        scores: dict[str, list[np.ndarray]] = {"meanAPE": [], "DE": []}
        top = []
        for seed in range(JITTER_SEEDS):
            pred = pgp.with_options(seed=seed, **opts).cluster(samples, ok, inp.ids, False)
            sc = det.score(pred, names=tuple(scores))
            for key in scores:
                scores[key].append(np.asarray(sc[key], np.float64))
            top.append(pred.probs[:, ok, 0])
        row = {}
        for key, vals in scores.items():
            a = np.stack(vals)[:, ok]  # (seeds, agents)
            row[key] = round(float(a.std(0).mean() / max(a.mean(0).std(), 1e-12)), 4)
        row["top_prob_std"] = round(float(np.stack(top).std(0).mean()), 4)
        out[name] = row
    return out


def _loop(quick: bool, pgp) -> dict:
    from dataclasses import replace

    from bench.bench_loop import cpu_rtf
    from detectors.detector import FailureDetector
    from predictors.baselines.kinematic import KinematicPredictor
    from scenarios.loader import load_scenario
    from sim.loop.closed_loop import run_episode
    from sim.loop.config import LoopConfig

    sc = load_scenario(SCENARIO, shift_level=0.0)
    ep = sc.episode.model_copy(update={"duration_s": 8.0 if quick else 40.0})
    sc = sc.model_copy(update={"episode": ep})
    # online detection off: the figure is the loop with the predictor, not the offline scoring
    cfg = LoopConfig(stop_when_ego_gone=False, online_detection=False)
    out = {}
    runs = (
        ("", pgp, cfg),
        ("predict_every_2_", pgp, replace(cfg, predict_every=2)),
        ("one_start_", pgp.with_options(**ONE_START), cfg),
        ("s100_", pgp.with_options(samples=100), cfg),
        ("kinematic_", KinematicPredictor(), cfg),
    )
    for prefix, pred, conf in runs:
        if not quick:  # CPU seconds of the 20-40 s stretch (bench_loop.cpu_rtf)
            rtf = cpu_rtf(20.0, 40.0, 1, "ungated", pred, FailureDetector(), None, config=conf)
            out[prefix + "loop_cpu_rtf"] = round(rtf, 2)
        res = run_episode(sc, 1, "ungated", pred, FailureDetector(), None, config=conf)
        loop_s = sum(res.timings_s[k] for k in STAGES)
        out[prefix + "loop_rtf"] = round(res.steps * sc.episode.step_s / loop_s, 3)
        if not prefix:
            out["steps"] = res.steps
            out["stage_ms_per_step"] = {
                k: round(1000 * res.timings_s[k] / max(res.steps, 1), 2) for k in STAGES
            }
    return out


def run(quick: bool = False) -> dict:
    """The figures of the module docstring (one torch thread)."""
    with one_torch_thread():
        pgp, weights, net_file = _predictor()
        out = {
            "weights": weights,
            "network": str(Path(net_file).name),
            "n_agents": list(N_AGENTS),
            "members": pgp.members,
            "samples": pgp.samples,
            "clusters": pgp.cfg.clusters,
            "n_init": pgp.n_init,
            "prune_after": pgp.prune_after,
            "max_iter": pgp.max_iter,
            "frames": list(pgp.frames) if pgp.frames is not None else None,
            "load_average_1min": round(os.getloadavg()[0], 2),
            "cores": os.cpu_count(),
        }
        out |= _timing(quick, pgp)
        out["loop"] = _loop(quick, pgp)
        out["load_average_1min_end"] = round(os.getloadavg()[0], 2)
        return out


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(run(quick="--quick" in sys.argv), indent=2))
