"""The allocator setting keeps an ensemble pass from faulting its buffers in again."""

from __future__ import annotations

import json
import subprocess
import sys

from predictors.grip.fast.allocator import keep_inference_buffers

# Run in a fresh interpreter: the heap of a test worker that ran other tests (Ray, Rerun,
# SUMO threads) is not the heap of a loop process, and its page faults are not this pass's.
_MEASURE = """
import json, resource, torch
from predictors.grip.predictor import GripPredictor
from predictors.grip.features import build_batch
from predictors.grip.model import GripConfig, GripNet
from predictors.data.synthetic import make_windows

torch.set_num_threads(1)  # the loop's setting; more threads only add their own buffers
pred = GripPredictor(GripNet(GripConfig(), 5, seeds=[0, 1, 2, 3, 4]))
faults = {}
for n in (50, 100):  # growing scenes: the heap must grow, then stay
    inp = make_windows(episodes=1, scenes_per_episode=1, agents=(n, n), seed=n).scene(0)
    batch = build_batch(inp.hist[None], inp.valid[None], inp.kind[None])
    for _ in range(30):  # warm-up: the heap grows to the pass's working set once
        pred._native(batch)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(10):  # the C pass only: Python's own small-object arenas aside
        pred._native(batch)
    faults[n] = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 10
print(json.dumps(faults))
"""


def test_thresholds_are_set_on_glibc_and_idempotent():
    assert keep_inference_buffers() is True
    assert keep_inference_buffers() is True


def test_warm_predicts_do_not_fault_their_buffers_in_again():
    out = subprocess.run(
        [sys.executable, "-c", _MEASURE], capture_output=True, text=True, check=True, timeout=300
    )
    faults = json.loads(out.stdout.strip().splitlines()[-1])
    # Measured in 8 fresh processes each: with the setting 0-13 faults per pass at N = 50
    # and 0-15 at N = 100; with glibc's defaults 77-271 at N = 50 (0-525 at N = 100).
    assert max(faults.values()) < 40, faults
