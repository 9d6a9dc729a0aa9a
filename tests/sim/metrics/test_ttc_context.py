"""The worst TTC moment's context on constructed scenes with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.metrics.episode import EpisodeMetrics
from sim.types import GateDecision
from tests.fakes.sim import straight_map
from tests.sim.metrics.test_episode import snap


def run(foe_at, ego_v=0.0, fallback_from=None, steps=30):
    """An ego from x = 50 at ``ego_v`` along +x and one foe at ``foe_at(t)``."""
    m = EpisodeMetrics(straight_map(), 0.1)
    for i in range(steps):
        t = i * 0.1
        fb = fallback_from is not None and i >= fallback_from
        m.decisions.append(t, GateDecision(fallback=fb, reason="alarm" if fb else "hold"))
        m.update(snap(t, 50.0 + ego_v * t, ego_v, 0.0, [foe_at(t)]))
    return m.finish()


def test_a_follower_closing_on_a_standing_ego_is_rear():
    res = run(lambda t: (10.0 + 10.0 * t, 0.0, 0.0, 10.0, 0.0), fallback_from=10)
    assert res["min_ttc_geometry"] == "rear" and res["min_ttc_with"] == "car"
    # the bumper gap 35.5 - 10 t m closes at 10 m/s: the minimum at the last step, 2.9 s in
    assert res["min_ttc_s"] == pytest.approx(0.65)
    assert res["min_ttc_t_s"] == pytest.approx(2.9)
    assert res["min_ttc_ego_speed_mps"] == 0.0
    assert res["min_ttc_in_fallback"] and res["min_ttc_since_switch_s"] == pytest.approx(1.9)


def test_the_ego_closing_on_a_standing_leader_is_front_and_nominal():
    res = run(lambda t: (90.0, 0.0, 0.0, 0.0, 0.0), ego_v=10.0)
    assert res["min_ttc_geometry"] == "front"
    assert res["min_ttc_ego_speed_mps"] == 10.0
    assert not res["min_ttc_in_fallback"] and np.isnan(res["min_ttc_since_switch_s"])


def test_no_ttc_no_context():
    res = run(lambda t: (60.0, 0.0, 0.0, 0.0, 0.0))  # both stand: TTC is never defined
    assert math.isinf(res["min_ttc_s"]) and res["min_ttc_geometry"] == ""
    assert np.isnan(res["min_ttc_t_s"]) and res["min_ttc_with"] == ""


def test_a_foe_from_the_side_is_crossing():
    res = run(lambda t: (72.0, -20.0 + 8.0 * t, math.pi / 2, 8.0, 0.0), ego_v=8.0)
    assert math.isfinite(res["min_ttc_s"])
    assert res["min_ttc_geometry"] == "crossing"
