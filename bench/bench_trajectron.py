"""Trajectron++-style ensemble speed: K = 5 members x 10 latent draws at N = 50 agents, and
the closed loop with it.

ONE thread (``torch.set_num_threads(1)``, the loop's setting); every variant is timed in the
SAME interleaved repetition loop (the machine is shared: a load spike hits all alike); min,
median and p95 in milliseconds. The shipped weights (``predictors/weights/trajectron``) are
used when present, else an untrained network of the same architecture.

- ``latency_ms``: end-to-end ``TrajectronPredictor.predict`` on one scene of ``N = 50``
  agents (features, the inference pass of ``fused.py``: encoders, prior, seeded draws,
  decoding of the distinct draws, dynamics; world frame, numpy); target median <= 10 ms;
- ``reference_ms``: the same predictions computed as before the inference pass
  (``tests/predictors/trajectron/reference.py``: the network's training-time methods, every
  draw decoded, numpy features by ``einsum``), and ``speedup_vs_reference``;
- ``member_loop_ms``: the K members as K separate ``K = 1`` predictors one after another
  (the baseline of the batched pass);
- ``grip_ms``: the shipped GRIP+++ ensemble's ``predict`` on the same scene (reference:
  the house's fast path), and ``ratio_to_grip`` of the medians;
- ``distinct_draws_per_agent``: mean number of distinct latent values among a member's 10
  draws on that scene (what decoding each distinct draw once saves);
- ``cpu_median_ms``: the median CPU time of this thread per call, every variant (a loaded
  machine stretches the wall clock more than the CPU time), and ``cpu_ratio_to_grip``;
- ``load_avg_1min``: the machine's load when the timing started (2 cores).

``loop`` (shipped weights only): one ``sumo_cross`` episode as ``bench_loop`` runs them
(every 0.1 s step predicts; the detector computes every score; ``gated:APE_all`` with the
shipped per-agent calibration ``predictors/weights/trajectron``; the fastest of
``repeats`` runs counts): ``loop_rtf`` (simulated over wall seconds of the loop's stages;
bar >= 5), the stage breakdown, bare world stepping over the same steps in the same run, and
the same episode with the kinematic predictor (``ungated``: ``kinematic_loop_rtf`` and its
stages), the loop's speed without a learned predictor; ``loop_cpu_rtf``: the same loop in
simulated seconds per CPU second (``bench_loop.cpu_rtf``, the 20-40 s stretch; the time spent
waiting for a core on a loaded host does not count; full mode only).
"""

from __future__ import annotations

import os
import time

import numpy as np
import torch

from bench.single_thread import one_torch_thread
from predictors import registry
from predictors.base import PredictorError
from predictors.data.synthetic import make_windows
from predictors.trajectron.draws import sample_latents
from predictors.trajectron.features import agent_inputs
from predictors.trajectron.fused import prior
from predictors.trajectron.model import TrajectronConfig, TrajectronNet
from predictors.trajectron.predictor import TrajectronPredictor, rows_to_tensors

N_AGENTS = 50
SAMPLES = 10
SCENARIO = "scenarios/presets/sumo_cross.toml"
POLICY = "gated:APE_all"
CALIBRATION = "predictors/weights/trajectron"


def _interleaved(
    fns: dict, reps: int, warmup: int = 3
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Wall-clock and this thread's CPU milliseconds of every call, by variant."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    wall: dict[str, list[float]] = {name: [] for name in fns}
    cpu: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(reps):
        for name, fn in fns.items():
            c0, t0 = time.thread_time(), time.perf_counter()
            fn()
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.thread_time() - c0)
    return (
        {name: np.asarray(v) * 1e3 for name, v in wall.items()},
        {name: np.asarray(v) * 1e3 for name, v in cpu.items()},
    )


def _stats(ms: np.ndarray) -> dict:
    return {
        "median": float(np.median(ms)),
        "p95": float(np.percentile(ms, 95)),
        "min": float(ms.min()),
    }


def _distinct_draws(pred: TrajectronPredictor, inp) -> float:
    """Mean number of distinct values among a member's draws for one agent."""
    t = rows_to_tensors(agent_inputs(inp.hist[None], inp.valid[None], inp.kind[None]))
    with torch.inference_mode():
        node = t["node"][0]
        probs, _ = prior(pred.fused.layout(), node, t["agg"][0], t["present"][0], t["cls"][0])
        z = sample_latents(probs, pred.samples, torch.Generator().manual_seed(pred.seed))
    return float(np.mean([len(set(row)) for row in z.reshape(-1, z.shape[-1]).tolist()]))


def _loop(quick: bool) -> dict:
    """The closed loop with the shipped ensemble (see the module docstring)."""
    from bench.bench_loop import STAGES, _bare_world, _best_episode, _figures, _scenario, cpu_rtf
    from sim.experiments.spec import RunSpec, build_components
    from sim.loop.config import LoopConfig

    duration, repeats = (15.0, 1) if quick else (40.0, 2)
    sc = _scenario(duration)
    spec = RunSpec(SCENARIO, predictor="trajectron", calibration=CALIBRATION)
    comps = build_components(spec, need_calibration=True)
    cfg = LoopConfig(stop_when_ego_gone=False)
    res = _best_episode(
        repeats, sc, 1, POLICY, comps.predictor, comps.detector, comps.calibration, config=cfg
    )
    world_rtf = max(_bare_world(sc, 1, res.steps) for _ in range(repeats))
    out = {
        "scenario": SCENARIO,
        "duration_s": duration,
        "repeats": repeats,
        "policy": POLICY,
        "inference": comps.predictor.inference,
        "target_loop_rtf": 5.0,
        **_figures(res, sc.episode.step_s, world_rtf),
    }
    out["meets_target"] = out["loop_rtf"] >= 5.0
    if not quick:  # the same loop in CPU seconds (bench_loop.cpu_rtf), load-robust
        args = (1, POLICY, comps.predictor, comps.detector, comps.calibration)
        out["loop_cpu_rtf"] = round(cpu_rtf(20.0, 40.0, *args, config=cfg), 2)
    # the same episode with the kinematic predictor (no learned model; ungated, as it has no
    # calibration here): the loop's speed without this predictor, in the same run
    kin = build_components(RunSpec(SCENARIO, predictor="kinematic"), need_calibration=False)
    ref = _best_episode(repeats, sc, 1, "ungated", kin.predictor, kin.detector, None, config=cfg)
    ref_figures = _figures(ref, sc.episode.step_s, world_rtf)
    out["kinematic_loop_rtf"] = ref_figures["loop_rtf"]
    out["kinematic_stage_ms_per_step"] = ref_figures["stage_ms_per_step"]
    assert set(out["stage_ms_per_step"]) == set(STAGES)
    return out


def run(quick: bool = False) -> dict:
    with one_torch_thread():
        return _run(quick)


def _run(quick: bool) -> dict:
    from tests.predictors.trajectron.reference import reference_predict_scenes

    try:
        predictor = registry.load("trajectron")
        weights = "shipped"
    except PredictorError:  # no shipped weights: time the architecture untrained
        predictor = TrajectronPredictor(TrajectronNet(TrajectronConfig(), 5), samples=SAMPLES)
        weights = "untrained"
    inp = make_windows(episodes=1, scenes_per_episode=1, agents=(N_AGENTS, N_AGENTS), seed=0)
    inp = inp.scene(0)
    members = [
        TrajectronPredictor(predictor.net.member(k), samples=predictor.samples)
        for k in range(predictor.members)
    ]
    grip = registry.load("grip")
    scene = (inp.hist[None], inp.valid[None], inp.kind[None])
    fns = {
        "latency": lambda: predictor.predict(inp),
        "reference": lambda: reference_predict_scenes(predictor, *scene),
        "member_loop": lambda: [m.predict(inp) for m in members],
        "grip": lambda: grip.predict(inp),
    }
    load = os.getloadavg()[0]
    ms, cpu_ms = _interleaved(fns, reps=10 if quick else 60)
    out = {name: _stats(v) for name, v in ms.items()}
    cpu = {name: float(np.median(v)) for name, v in cpu_ms.items()}
    res = {
        "weights": weights,
        "agents": N_AGENTS,
        "members": predictor.members,
        "samples": predictor.samples,
        "inference": predictor.inference,
        "grip_inference": grip.inference,
        "load_avg_1min": round(load, 2),
        "latency_ms": out["latency"],
        "reference_ms": out["reference"],
        "member_loop_ms": out["member_loop"],
        "grip_ms": out["grip"],
        "cpu_median_ms": cpu,
        "ratio_to_grip": out["latency"]["median"] / out["grip"]["median"],
        "cpu_ratio_to_grip": cpu["latency"] / cpu["grip"],
        "speedup_vs_reference": out["reference"]["median"] / out["latency"]["median"],
        "speedup_vs_member_loop": out["member_loop"]["median"] / out["latency"]["median"],
        "distinct_draws_per_agent": _distinct_draws(predictor, inp),
        "target_ms": 10.0,
        "meets_target": out["latency"]["median"] <= 10.0,
    }
    if weights == "shipped":
        res["loop"] = _loop(quick)
    return res


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(run(quick="--quick" in sys.argv), indent=2))
