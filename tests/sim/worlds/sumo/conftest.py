"""Shared fixtures of the SUMO backend tests: worlds that always close, small scenarios (the
private net cache is in ``tests/sim/worlds/conftest.py``)."""

from __future__ import annotations

import pytest

from scenarios.spec import Demand, Ego, Episode, Mix, Network, Scenario, Signals, TurnRatios


@pytest.fixture
def make_world():
    """Factory of SumoWorlds, each closed after the test (one libsumo per process)."""
    from sim.worlds.sumo.world import SumoWorld

    worlds = []

    def make(scenario: Scenario, **kwargs):
        world = SumoWorld(scenario, **kwargs)
        worlds.append(world)
        return world

    yield make
    for world in worlds:
        world.close()


def mixed(warmup_s: float = 20.0, duration_s: float = 10.0) -> Scenario:
    """A small default-like scenario: 2 lanes, 600 users/h/approach, mixed, crossings on."""
    return Scenario(
        network=Network(lanes=2, approach_length_m=120.0, crossings=True),
        demand=Demand(flow_vph=600.0),
        ego=Ego(approach="south", turn="left", start_offset_m=40.0),
        episode=Episode(warmup_s=warmup_s, duration_s=duration_s, radius_m=70.0),
    )


@pytest.fixture
def mixed_scenario():
    """Factory of :func:`mixed` scenarios."""
    return mixed


@pytest.fixture
def red_light_scenario() -> Scenario:
    """Ego straight from the south into a red, heavy east-west traffic that does not yield."""
    return Scenario(
        network=Network(lanes=2, signals=Signals(cycle_s=60.0, green_split=0.1)),
        demand=Demand(
            flow_vph=3000.0,
            flow_scale={"south": 0.0, "north": 0.0},
            turns=TurnRatios(straight=1.0, left=0.0, right=0.0),
            mix=Mix(car=1.0, truck=0.0, bus=0.0, motorcycle=0.0, bicycle=0.0, pedestrian=0.0),
        ),
        behavior={"jm_ignore_junction_foe_prob": 1.0, "jm_ignore_foe_prob": 1.0},
        ego=Ego(approach="south", turn="straight", start_offset_m=30.0, target_speed_mps=13.0),
        episode=Episode(warmup_s=20.0, duration_s=8.0),
    )
