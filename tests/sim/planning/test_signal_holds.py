"""Which vehicles their red light holds (sim.planning.signal_holds), and the gap check that
lets the ego go past a car approaching its red."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from predictors.base import KINDS
from sim.planning.planner import PlannerConfig, fallback_planner, nominal_planner
from sim.planning.signal_holds import held_at_red
from sim.types import ConflictZone, GateDecision
from tests.fakes.sim import cv_prediction, scene, straight_map

CENTRE = np.array([70.0, 0.0])
HEAD = np.array([[70.0, -10.0]])  # the end of the northbound lane, 10 m south of the centre


def northbound(y: float, speed: float, letters=("r",), heads=HEAD, kind="car"):
    """The ego standing at x = 50 and a vehicle driving north at (70, y)."""
    snap = scene(0.0, 50.0, 0.0, [(70.0, y, np.pi / 2, speed)])
    snap.kind[1] = KINDS.index(kind)
    return dataclasses.replace(snap, signal_xy=heads, signal_state=np.array(letters))


@pytest.mark.parametrize(
    ("y", "speed", "letters", "kind", "held"),
    [
        (-60.0, 12.0, ("r",), "car", True),  # 50 m out: 24 m of braking at 3 m/s^2 fits
        (-60.0, 12.0, ("G",), "car", False),  # green: it goes
        (-60.0, 12.0, ("y",), "car", False),  # amber: it may go
        (-20.0, 12.0, ("r",), "car", False),  # 10 m out at 12 m/s: it cannot stop, it runs
        (-20.0, 3.0, ("r",), "bicycle", True),  # bicycles obey the vehicle heads
        (-20.0, 1.2, ("r",), "pedestrian", False),  # not a vehicle head's road user
        (-5.0, 8.0, ("r",), "car", False),  # past its head, in the junction: it clears it
    ],
)
def test_held_only_before_a_red_it_can_stop_for(y, speed, letters, kind, held):
    snap = northbound(y, speed, letters, kind=kind)
    assert held_at_red(snap, np.array([1]), CENTRE, 3.0).tolist() == [held]


def test_every_link_of_its_lane_end_must_stop_it():
    """One lane end, two movements (a straight red, a right-turn green): it may be turning."""
    heads = np.array([[70.0, -10.0], [70.0, -10.0]])

    def held(letters, at=heads) -> bool:
        snap = northbound(-60.0, 12.0, letters, at)
        return bool(held_at_red(snap, np.array([1]), CENTRE, 3.0)[0])

    assert not held(("r", "g")) and held(("r", "r"))
    # a head in the next lane (3.2 m across) or behind it is not its own
    assert not held(("r", "r"), np.array([[73.2, -10.0], [70.0, -70.0]]))


@pytest.mark.parametrize("make", [nominal_planner, fallback_planner])
def test_a_car_approaching_its_red_does_not_hold_the_ego_at_its_line(make):
    """Standing at its line with a long green, the ego waits for a car crossing its path at
    12 m/s, 50 m out (its extension runs it through the zone), unless that car faces red."""
    zone = ConflictZone(center=CENTRE, radius_m=3.0, ego_s_m=70.0, movement="S->N")
    road = dataclasses.replace(straight_map(stop_s=66.0, zones=(zone,)), junction_center=CENTRE)

    def first_plan(letters, cfg=PlannerConfig()):
        snap = scene(0.0, 66.0 - 1.0 - 2.25, 0.0, [(70.0, -60.0, np.pi / 2, 12.0)], "G", 30.0)
        snap = dataclasses.replace(snap, signal_xy=HEAD, signal_state=np.array(letters))
        planner = make(cfg)
        planner.reset()
        return planner.plan(snap, road, cv_prediction(snap), GateDecision(fallback=True))

    assert first_plan(("G",)).reason == "gap"
    red = first_plan(("r",))
    assert red.reason != "gap" and red.accel_mps2 > 0.0
    # without SPaT the ego does not know it will be out before that car's green
    assert first_plan(("r",), PlannerConfig(spat=False)).reason == "gap"
