"""The ego's SPaT: ``Snapshot.ego_signal_red_in_s`` against the signal letters SUMO shows it
step by step (a 20 s cycle, the ego held standing before its stop line)."""

from __future__ import annotations

import math

import pytest

from scenarios.spec import Demand, Ego, Episode, Network, Scenario, Signals


def test_red_in_counts_down_through_green_and_amber_to_the_red(make_world) -> None:
    scenario = Scenario(
        network=Network(
            lanes=1,
            approach_length_m=120.0,
            crossings=False,
            signals=Signals(cycle_s=20.0, green_split=0.5, yellow_s=3.0),
        ),  # fmt: skip
        demand=Demand(flow_vph=100.0),
        ego=Ego(approach="south", turn="straight", start_offset_m=40.0),
        episode=Episode(warmup_s=5.0, duration_s=24.0),
    )
    world = make_world(scenario)
    snaps = [world.reset(2)]
    while not world.done:
        snaps.append(world.step(-9.0))  # standing: the same signal head all along
    rows = [(s.ego_signal, s.ego_signal_red_in_s) for s in snaps if s.has_ego]
    assert {letter for letter, _ in rows} >= {"G", "y", "r"}  # a whole cycle was seen
    dt = snaps[1].t_s - snaps[0].t_s
    changes = 0
    for (a, ra), (b, rb) in zip(rows[:-1], rows[1:], strict=True):
        if b == "r":
            assert rb == 0.0
        if a != "r" and b == "r":  # the countdown reached the red when the red came
            assert ra == pytest.approx(dt, abs=1e-6)
            changes += 1
        elif a != "r" and b != "r":  # green and amber: one countdown, no jump at the amber
            assert rb == pytest.approx(ra - dt, abs=1e-6)
        elif a == "r" and b != "r":  # a new green: its green plus its amber
            assert 3.0 < rb <= 20.0 and math.isfinite(rb)
    assert changes >= 1
