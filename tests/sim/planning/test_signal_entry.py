"""The entry rules at a signal: the SPaT rule (enter only with green enough left to get out
of the junction, ``PlannerConfig.spat``), an ego creeping at its line that has not entered
yet, and a committed ego that clears the junction whatever the signal says.

The road: stop line at 66 m, one conflict zone 67-73 m (the junction), the ego 4.5 m long
(its front at 65 m is the wall ``stop_margin_m`` before the line). From a standstill there,
the go profile gets the rear out of the junction in ~4.1 s (both planners), 5.1 s with the
1 s margin."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim.planning.planner import PlannerConfig, fallback_planner, nominal_planner
from sim.types import ConflictZone, GateDecision
from tests.fakes.sim import cv_prediction, scene, straight_map

HALF = 2.25  # the ego's half length
LINE, J_HI = 66.0, 73.0
ZONE = ConflictZone(center=np.array([70.0, 0.0]), radius_m=3.0, ego_s_m=70.0, movement="S->N")
ROAD = straight_map(stop_s=LINE, zones=(ZONE,))
PLANNERS = [nominal_planner, fallback_planner]


def plan_once(planner, ego_x, ego_v, signal="G", red_in_s=np.inf, others=()):
    planner.reset()
    snap = scene(0.0, ego_x, ego_v, list(others), signal, red_in_s)
    pred = cv_prediction(snap) if others else None
    return planner.plan(snap, ROAD, pred, GateDecision(fallback=planner.conservative))


def drive(planner, ego_x, ego_v, signal_at, others_at=lambda t: [], seconds=12.0):
    """Integrate the ego on the planner's commands; ``signal_at(t) -> (letter, red_in_s)``,
    ``others_at(t) -> [(x, y, heading, speed)]``. Returns ``(t, front, speed)`` per step."""
    x, v, dt = ego_x, ego_v, 0.1
    rows = []
    planner.reset()
    gate = GateDecision(fallback=planner.conservative)
    for i in range(round(seconds / dt)):
        t = i * dt
        letter, red_in = signal_at(t)
        snap = scene(t, x, v, others_at(t), letter, red_in)
        pred = cv_prediction(snap) if snap.num_agents > 1 else None
        res = planner.plan(snap, ROAD, pred, gate)
        v = max(0.0, v + res.accel_mps2 * dt)
        x += v * dt
        rows.append((t + dt, x + HALF, v))
    return np.array(rows)


@pytest.mark.parametrize("make", PLANNERS)
def test_standing_at_the_line_it_enters_only_with_green_enough_left(make):
    late = plan_once(make(), LINE - 1.0 - HALF, 0.0, "G", red_in_s=4.0)
    assert late.reason == "signal"
    assert late.planned_s_m[-1] + HALF <= LINE - 1.0 + 1e-6  # held at the wall
    early = plan_once(make(), LINE - 1.0 - HALF, 0.0, "G", red_in_s=8.0)
    assert early.accel_mps2 > 0.0 and early.planned_s_m[-1] + HALF > LINE
    # without SPaT (or without the crossing rules) the end of the green is unknown: it goes
    blind = plan_once(make(PlannerConfig(spat=False)), LINE - 1.0 - HALF, 0.0, "G", 4.0)
    assert blind.accel_mps2 > 0.0


def _late_green_then_next(t: float) -> tuple[str, float]:
    """Green with 4.5 s left at t = 0 (amber from 1.5 s), red 4.5-10 s, then a long green."""
    if t < 4.5:
        return ("G" if t < 1.5 else "y"), 4.5 - t
    return ("r", 0.0) if t < 10.0 else ("G", 37.0 - t)


@pytest.mark.parametrize("make", PLANNERS)
def test_a_late_green_is_waited_out_and_the_next_one_taken(make):
    rows = drive(make(), LINE - 1.0 - HALF, 0.0, _late_green_then_next, seconds=18.0)
    t, front, v = rows.T
    assert front[t <= 10.0].max() <= LINE  # not in before the next green
    assert (front - 4.5 > J_HI).any()  # then across it
    inside = (front > LINE) & (front - 4.5 < J_HI)
    assert v[inside][1:].min() > 1.0  # never standing in the junction


@pytest.mark.parametrize("make", PLANNERS)
def test_a_blocked_exit_that_clears_late_in_the_green_is_not_entered(make):
    """Seed 37's shape: the ego waits at its line for the exit (a car standing just past
    the junction), which clears 2 s before the amber ends: too late to cross. Entering then
    leaves the ego in the junction when the crossing traffic gets its green."""

    def signal(t: float) -> tuple[str, float]:
        return ("G", 5.0 - t) if t < 5.0 else ("r", 0.0)

    def others(t: float) -> list:
        return [(J_HI + 4.0, 0.0, 0.0, 0.0)] if t < 3.0 else []

    rows = drive(make(), LINE - 12.0, 4.0, signal, others, seconds=10.0)
    t, front, v = rows.T
    assert front.max() <= LINE  # it stopped at the line and stayed
    assert v[-1] < 0.05
    # with the exit clear from the start and the same signal it is across before the red
    # (the rule holds the ego only when the green is short, not at every blocked exit)
    free = drive(make(), LINE - 12.0, 4.0, lambda t: ("G", 30.0), seconds=10.0)
    assert (free[:, 1] - 4.5 > J_HI).any()


@pytest.mark.parametrize("make", PLANNERS)
@pytest.mark.parametrize("signal", ["G", "y"])
def test_an_ego_creeping_past_the_margin_has_not_entered_yet(make, signal):
    """Its front 0.2 m past the stop margin, creeping at 0.6 m/s with 2 s of green or amber
    left: it can no longer stop at the margin comfortably but still before the line, so it
    does (it entered before: seed 37, at the end of its green)."""
    rows = drive(make(), LINE - 0.8 - HALF, 0.6, lambda t: (signal, max(0.0, 2.0 - t)), seconds=6.0)
    assert rows[:, 1].max() <= LINE
    assert rows[-1, 2] < 0.05


@pytest.mark.parametrize("make", PLANNERS)
def test_a_committed_ego_clears_the_junction_whatever_the_signal(make):
    """At 8 m/s, 2 m before the line (no comfortable stop left) with 1 s of amber: it goes
    on without braking and is out of the junction; inside at red it does not stop either."""
    rows = drive(make(), LINE - 2.0 - HALF, 8.0, lambda t: ("y", max(0.0, 1.0 - t)), seconds=3.0)
    assert (rows[:, 1] - 4.5 > J_HI).any()
    assert rows[:, 2].min() >= 5.0 - 1e-9  # the fallback's creep cap at the least
    inside = drive(make(), LINE + 1.0 - HALF, 4.0, lambda t: ("r", 0.0), seconds=3.0)
    assert (inside[:, 1] - 4.5 > J_HI).any() and inside[:, 2].min() >= 4.0 - 1e-9


def test_spat_is_one_of_the_crossing_rules():
    cfg = PlannerConfig()
    assert cfg.crossing_rules and cfg.spat and cfg.spat_margin_s == 1.0
    off = dataclasses.replace(cfg, crossing_rules=False)
    assert plan_once(nominal_planner(off), LINE - 1.0 - HALF, 0.0, "G", 4.0).accel_mps2 > 0.0
