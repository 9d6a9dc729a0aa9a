"""Predictor speed: batched K=5 ensemble inference vs member loops, GFLOP/s, training rate.

All inference figures on ONE thread (``torch.set_num_threads(1)``), the loop's setting. The
machine is shared and noisy, so every variant is timed in the SAME repetition loop
(interleaved: a load spike hits all of them alike) and ratios use medians of that loop; min,
median and p95 are reported.

- ``inference``: the path the predictor runs (``GripPredictor.inference``);
- ``latency_ms[N]``: end-to-end ``GripPredictor.predict`` (features, network, probabilities,
  world frame, numpy) for one scene of ``N`` agents, on the C library where it builds;
- ``forward_ms[N]``: the network alone on prebuilt features (the C pass,
  ``predictors.grip.fast.stacked.NativePass``, one C call); ``forward_torch_ops_ms[N]``: the
  torch path's network (``predictors.grip.predictor.torch_forward``: ``GripNet.forward`` and
  the world frame), and ``native_speedup`` the ratio of the two;
  ``train_pass_ms[N]``: the differentiable stacked pass of training (``GripNet.forward``);
- ``loop_reference_ms[N]``: the same K members evaluated one after another with stock torch
  ops (``F.linear``, ``F.conv1d``, ``torch.gru_cell``; ``member_loop_forward`` of
  ``tests/predictors/grip/reference.py``, the tests' reference, imported from there so that
  the package keeps one torch forward), features built once: the member-loop baseline of
  ``forward_ms``;
- ``loop_members_ms[N]``: K separate ``K = 1`` predictors (each the same path with one
  member) one after another, end to end: the baseline of ``latency_ms``;
- ``speedup_vs_*``: loop time / batched time (target >= 3);
- ``gflops``: analytic FLOPs of the forward (``predictors.grip.model.count_flops``) over its
  median time, and ``ratio_to_matmul``: a 1024^3 float32 matmul's GFLOP/s (timed inside the
  same loop) over it (target <= 3);
- ``train_samples_per_s``: member-samples per second of the two-stage trainer (2 threads);
- ``size_tradeoff``: at N = 50, the shipped architecture against the same network at half
  the widths (untrained; speed does not depend on the weights), in one interleaved loop:
  latency, member-loop speed-up and matmul ratio of each, showing that a smaller model buys
  latency with FLOP efficiency.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numpy as np
import torch

from predictors.data.synthetic import make_windows
from predictors.grip.features import SceneBatch, build_batch
from predictors.grip.model import GripConfig, GripNet, count_flops
from predictors.grip.predictor import GripPredictor, torch_forward
from predictors.grip.train import TrainConfig, _Data, _losses
from tests.predictors.grip.reference import member_loop_forward

MATMUL_N = 1024


def _interleaved(fns: dict, reps: int, every: dict | None = None, warmup: int = 3) -> dict:
    """Time every function once per repetition, in turn; ``every[name]`` thins a slow one."""
    every = every or {}
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    out: dict[str, list[float]] = {name: [] for name in fns}
    for i in range(reps):
        for name, fn in fns.items():
            if i % every.get(name, 1):
                continue
            t0 = time.perf_counter()
            fn()
            out[name].append(time.perf_counter() - t0)
    return {name: np.asarray(v) * 1e3 for name, v in out.items()}


def _network(pred: GripPredictor) -> Callable[[SceneBatch], object]:
    """The network pass ``pred`` runs on prebuilt features: the C pass, else the torch path."""
    if pred._native is not None:
        return pred._native
    return lambda batch: torch_forward(pred.net, batch)


def _stats(ms: np.ndarray) -> dict:
    return {
        "median": float(np.median(ms)),
        "p95": float(np.percentile(ms, 95)),
        "min": float(ms.min()),
    }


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


HALF_WIDTH = GripConfig(hidden=16, graph_feature=32, decoder_hidden=16, maneuver_hidden=16)


def _size_tradeoff(reps: int, mm: tuple[torch.Tensor, torch.Tensor]) -> dict:
    """The shipped widths vs half widths at N = 50 (see the module docstring)."""
    n = 50
    inp = make_windows(episodes=1, scenes_per_episode=1, agents=(n, n), seed=n).scene(0)
    batch = build_batch(inp.hist[None], inp.valid[None], inp.kind[None])
    fns, cfgs = {}, {"shipped": GripConfig(), "half_width": HALF_WIDTH}
    for name, cfg in cfgs.items():
        net = GripNet(cfg, 5, seeds=[0, 1, 2, 3, 4])
        pred = GripPredictor(net)
        fns[f"{name}.forward"] = lambda f=_network(pred): f(batch)
        fns[f"{name}.latency"] = lambda p=pred: p.predict(inp)
        fns[f"{name}.loop"] = lambda m=net: member_loop_forward(m, batch)
    fns["matmul"] = lambda: mm[0] @ mm[1]
    with torch.inference_mode():
        ms = _interleaved(fns, reps, every={"matmul": 5})
    med = {k: float(np.median(v)) for k, v in ms.items()}
    mm_gflops = 2 * MATMUL_N**3 / (med["matmul"] * 1e-3) / 1e9
    out: dict = {"agents": n}
    for name, cfg in cfgs.items():
        flops = count_flops(cfg, 5, n)
        gflops = flops / (med[f"{name}.forward"] * 1e-3) / 1e9
        out[name] = {
            "mflop": flops / 1e6,
            "latency_ms": med[f"{name}.latency"],
            "forward_ms": med[f"{name}.forward"],
            "speedup_vs_reference_loop": med[f"{name}.loop"] / med[f"{name}.forward"],
            "ratio_to_matmul": mm_gflops / gflops,
        }
    return out


def run(quick: bool = False) -> dict:
    old = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        reps = 20 if quick else 300
        cfg = GripConfig()
        net = GripNet(cfg, 5, seeds=[0, 1, 2, 3, 4])
        pred = GripPredictor(net)
        network = _network(pred)
        singles = [GripPredictor(net.member(k)) for k in range(5)]
        a, b = torch.randn(MATMUL_N, MATMUL_N), torch.randn(MATMUL_N, MATMUL_N)
        out: dict = {"members": 5, "threads": 1, "load_avg_1min": os.getloadavg()[0]}
        out["native_kernels"] = pred._native is not None
        out["inference"] = pred.inference
        out["by_agents"] = {}
        matmul_ms: list[np.ndarray] = []
        for n in (10, 50, 100):
            inp = make_windows(episodes=1, scenes_per_episode=1, agents=(n, n), seed=n).scene(0)
            batch = build_batch(inp.hist[None], inp.valid[None], inp.kind[None])
            with torch.inference_mode():
                ms = _interleaved(
                    {
                        "forward": lambda b=batch: network(b),
                        "forward_torch_ops": lambda b=batch: torch_forward(net, b),
                        "train_pass": lambda b=batch: net(b),
                        "loop_reference": lambda b=batch: member_loop_forward(net, b),
                        "latency": lambda i=inp: pred.predict(i),
                        "loop_members": lambda i=inp: [p.predict(i) for p in singles],
                        "matmul": lambda: a @ b,
                    },
                    reps,
                    every={"matmul": 10 if not quick else 5},
                )
            matmul_ms.append(ms["matmul"])
            flops = count_flops(cfg, 5, n)
            gflops = flops / (np.median(ms["forward"]) * 1e-3) / 1e9
            mm_gflops = 2 * MATMUL_N**3 / (np.median(ms["matmul"]) * 1e-3) / 1e9
            out["by_agents"][str(n)] = {
                **{f"{k}_ms": _stats(v) for k, v in ms.items() if k != "matmul"},
                "speedup_vs_reference_loop": float(
                    np.median(ms["loop_reference"]) / np.median(ms["forward"])
                ),
                "native_speedup": float(
                    np.median(ms["forward_torch_ops"]) / np.median(ms["forward"])
                ),
                "speedup_vs_member_predictors": float(
                    np.median(ms["loop_members"]) / np.median(ms["latency"])
                ),
                "mflop": flops / 1e6,
                "gflops": gflops,
                "matmul_gflops": mm_gflops,
                "ratio_to_matmul": mm_gflops / gflops,
            }
        all_mm = np.concatenate(matmul_ms)
        out["matmul_gflops"] = 2 * MATMUL_N**3 / (np.median(all_mm) * 1e-3) / 1e9
        out["size_tradeoff"] = _size_tradeoff(10 if quick else 100, (a, b))
        out.update(_train_rate(quick))
        return out
    finally:
        torch.set_num_threads(old)


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=2))
