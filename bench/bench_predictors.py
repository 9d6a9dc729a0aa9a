"""Predictor speed: batched K=5 ensemble inference vs member loops, GFLOP/s, training rate.

All inference figures on ONE thread (``torch.set_num_threads(1)``), the loop's setting:

- ``latency_ms[N]``: end-to-end ``GripPredictor.predict`` (features, stacked forward, world
  frame) for one scene of ``N`` agents, median and p95;
- ``loop_reference_ms[N]``: the same K members evaluated one after another with stock torch
  ops (``F.linear``, ``F.conv1d``, ``torch.gru_cell``; ``ensemble.reference_forward``),
  features built once; ``loop_members_ms[N]``: K separate ``K = 1`` predictors in a loop;
- ``speedup_vs_*``: loop time / batched time (target >= 3);
- ``gflops``: analytic FLOPs of the stacked forward (``grip.count_flops``) over its time, and
  ``ratio_to_matmul`` against a 1024^3 float32 matmul timed in the same run (target <= 3);
- ``train_samples_per_s``: member-samples per second of the two-stage trainer (2 threads).
"""

from __future__ import annotations

import time

import numpy as np
import torch

from predictors.ensemble import GripPredictor, member_loop_forward
from predictors.features import build_batch
from predictors.grip import GripConfig, GripNet, count_flops
from predictors.synthetic import make_windows
from predictors.train import TrainConfig, _Data, _losses


def _times(fn, reps: int, warmup: int = 3) -> np.ndarray:
    for _ in range(warmup):
        fn()
    out = np.empty(reps)
    for i in range(reps):
        t0 = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - t0
    return out * 1e3


def _stats(ms: np.ndarray) -> dict:
    return {
        "median": float(np.median(ms)),
        "p95": float(np.percentile(ms, 95)),
        "min": float(ms.min()),
    }


def _matmul_gflops(reps: int) -> float:
    a, b = torch.randn(1024, 1024), torch.randn(1024, 1024)
    ms = _times(lambda: a @ b, reps, warmup=2)
    return 2 * 1024**3 / (np.median(ms) * 1e-3) / 1e9


def _train_rate(quick: bool) -> dict:
    torch.set_num_threads(2)
    w = make_windows(episodes=4, scenes_per_episode=64, agents=(4, 16), seed=0)
    data = _Data(w)
    cfg = TrainConfig(members=5)
    net = GripNet(cfg.arch, 5)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    rng = np.random.default_rng(0)
    steps = 3 if quick else 12
    samples = 0
    t0 = 0.0
    for s in range(steps + 3):
        if s == 3:
            t0 = time.perf_counter()  # three warm-up steps
            samples = 0
        idx = rng.integers(0, len(data), size=5 * cfg.batch_scenes)
        b, label, ok, fut = data.batch(idx, members=5)
        reg, man, _, _ = _losses(net, b, label, ok, fut, False, 0, cfg)
        opt.zero_grad()
        (reg + man).sum().backward()
        opt.step()
        samples += int(ok.sum())
    dt = time.perf_counter() - t0
    return {"train_samples_per_s": samples / dt, "train_step_ms": dt / steps * 1e3}


def run(quick: bool = False) -> dict:
    old = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        reps = 20 if quick else 200
        matmul = _matmul_gflops(5 if quick else 20)
        cfg = GripConfig()
        net = GripNet(cfg, 5, seeds=[0, 1, 2, 3, 4])
        pred = GripPredictor(net)
        singles = [GripPredictor(net.member(k)) for k in range(5)]
        out: dict = {"members": 5, "threads": 1, "matmul_gflops": matmul, "by_agents": {}}
        for n in (10, 50, 100):
            inp = make_windows(episodes=1, scenes_per_episode=1, agents=(n, n), seed=n).scene(0)
            batch = build_batch(inp.hist[None], inp.valid[None], inp.kind[None])
            with torch.inference_mode():
                fwd = _times(lambda b=batch: net(b), reps)
                loop_ref = _times(lambda b=batch: member_loop_forward(net, b), reps)
            e2e = _times(lambda i=inp: pred.predict(i), reps)
            loop_members = _times(lambda i=inp: [p.predict(i) for p in singles], reps)
            flops = count_flops(cfg, 5, n)
            gflops = flops / (np.median(fwd) * 1e-3) / 1e9
            out["by_agents"][str(n)] = {
                "latency_ms": _stats(e2e),
                "forward_ms": _stats(fwd),
                "loop_reference_ms": _stats(loop_ref),
                "loop_members_ms": _stats(loop_members),
                "speedup_vs_reference_loop": float(np.median(loop_ref) / np.median(fwd)),
                "speedup_vs_member_predictors": float(np.median(loop_members) / np.median(e2e)),
                "mflop": flops / 1e6,
                "gflops": gflops,
                "ratio_to_matmul": matmul / gflops,
            }
        out.update(_train_rate(quick))
        return out
    finally:
        torch.set_num_threads(old)


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=2))
