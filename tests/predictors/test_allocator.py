"""The allocator setting keeps an ensemble pass from faulting its buffers in again."""

from __future__ import annotations

import resource

import torch

from predictors.allocator import keep_inference_buffers
from predictors.ensemble import GripPredictor
from predictors.grip import GripConfig, GripNet
from predictors.synthetic import make_windows


def _minor_faults() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt


def test_thresholds_are_set_on_glibc_and_idempotent():
    assert keep_inference_buffers() is True
    assert keep_inference_buffers() is True


def test_warm_predicts_do_not_fault_their_buffers_in_again():
    torch.set_num_threads(1)  # the loop's setting; more threads only add their own buffers
    pred = GripPredictor(GripNet(GripConfig(), 5, seeds=[0, 1, 2, 3, 4]))
    faults = {}
    for n in (50, 100):  # growing scenes: the heap must grow, then stay
        inp = make_windows(episodes=1, scenes_per_episode=1, agents=(n, n), seed=n).scene(0)
        for _ in range(30):  # warm-up: the heap grows to the pass's working set once
            pred.predict(inp)
        before = _minor_faults()
        for _ in range(10):
            pred.predict(inp)
        faults[n] = (_minor_faults() - before) / 10
    # glibc's defaults measured here: 40-400 faults per pass at N = 50 and 300-1000 at 100.
    assert max(faults.values()) < 10, faults
