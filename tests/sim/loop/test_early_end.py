"""LoopConfig.end_after_cleared_s: the episode ends that long after the ego cleared the
junction, with the metrics of the shortened episode saying so; off, nothing changes."""

from __future__ import annotations

import math

import pytest

from sim.errors import SimError
from sim.experiments.spec import RunSpec
from sim.loop.closed_loop import run_episode
from sim.loop.config import LoopConfig
from tests.fakes.sim import ConstantVelocityPredictor, short

SEED = 2  # the ego appears at 10.6 s, crosses 16.2 s later and leaves on its exit at 30.4 s


def _run(margin: float | None):
    cfg = LoopConfig(end_after_cleared_s=margin)
    return run_episode(short(0.0, 40.0), SEED, "ungated", ConstantVelocityPredictor(), config=cfg)


def test_an_episode_ends_the_margin_after_the_ego_cleared_the_junction() -> None:
    full, early = _run(None), _run(2.0)
    f, e = full.metrics, early.metrics
    assert f["ended"] == "ego_left" and e["ended"] == "cleared"
    assert f["crossed"] and e["crossed"] and e["time_to_cross_s"] == f["time_to_cross_s"]
    # it ran until 2 s after the step it crossed at (time_to_cross_s counts from the first
    # step with the ego, the first decision; the episode's first step is t = 10 s)
    times = [t for t, _ in early.decisions]
    cleared_at = times[0] + f["time_to_cross_s"]
    assert times[-1] == pytest.approx(cleared_at + 2.0)
    assert e["duration_s"] == pytest.approx(times[-1] - 10.0 + 0.1)
    assert early.steps < full.steps
    # the same episode until then: the same decisions, the first steps' metrics agree
    assert list(early.decisions) == list(full.decisions)[: len(early.decisions)]
    assert e["collision"] == f["collision"] is False
    assert e["min_ttc_s"] >= f["min_ttc_s"]  # a minimum over fewer steps


def test_the_margin_is_checked() -> None:
    for bad in (-1.0, math.inf, math.nan):
        with pytest.raises(SimError, match="end_after_cleared_s"):
            LoopConfig(end_after_cleared_s=bad)
        with pytest.raises(SimError, match="end_after_cleared_s"):
            RunSpec("sumo_cross", end_after_cleared_s=bad)
