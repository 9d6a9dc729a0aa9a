"""Every shipped preset loads at the dial's levels, and its shift moves what it promises."""

from __future__ import annotations

import pytest

from scenarios import load_scenario
from scenarios.loader import preset_names, preset_path
from scenarios.spec import SHIFT_AXES, Backend, LeftTurn, NetworkType

# highway_intersection.toml belongs to the highway engineer; it is tested whenever present
PRESETS = preset_names()


@pytest.mark.parametrize("name", PRESETS)
@pytest.mark.parametrize("level", [0.0, 0.5, 1.0])
def test_preset_loads(name: str, level: float) -> None:
    scenario = load_scenario(preset_path(name), shift_level=level)
    assert scenario.name == name
    assert scenario.shift_level == level
    assert sum(scenario.demand.mix.shares().values()) == pytest.approx(1.0)
    if level > 0:
        assert scenario.shift_axes  # every preset has a shift


@pytest.mark.parametrize("name", PRESETS)
def test_each_axis_alone_loads(name: str) -> None:
    for axis in SHIFT_AXES:
        load_scenario(preset_path(name), shift_level=1.0, shift_axes=[axis])


def test_sumo_cross_is_the_in_distribution_intersection() -> None:
    s = load_scenario(preset_path("sumo_cross"))
    assert s.backend is Backend.SUMO
    assert s.network.type is NetworkType.CROSS and s.network.lanes == 2
    assert s.network.crossings and s.network.signals.enabled
    assert s.network.signals.left is LeftTurn.PERMISSIVE
    assert s.demand.mix.pedestrian > 0 and s.demand.mix.bicycle > 0
    assert s.behavior.red_light_share == 0.0 and s.behavior.jm_ignore_foe_prob == 0.0
    assert (s.ego.approach.value, s.ego.turn.value) == ("south", "straight")
    # 120 s: long enough for the ego to cross at every shift level (the level-0 data sets were
    # collected at 60 s; no other level-0 value changed)
    assert s.episode.duration_s == 120.0 and s.episode.radius_m == 70.0


def test_sumo_cross_shift_targets() -> None:
    base = load_scenario(preset_path("sumo_cross"))
    top = load_scenario(preset_path("sumo_cross"), shift_level=1.0)
    assert top.behavior.red_light_share == 0.3 and top.behavior.red_light_window_s == 4.0
    # reckless drivers are a share, not a per-step probability for every driver
    assert top.behavior.ignore_foes_share == 0.1
    assert top.behavior.jm_ignore_foe_prob == 0.0
    assert top.behavior.jm_ignore_junction_foe_prob == 0.0
    assert top.behavior.speed_factor_dev == 0.3
    assert top.behavior.impatience > base.behavior.impatience
    assert top.behavior.sigma > base.behavior.sigma
    for kind in ("bicycle", "pedestrian", "truck"):
        assert getattr(top.demand.mix, kind) > getattr(base.demand.mix, kind)
    # denser traffic on the cross arms (the ego's own arm would saturate), more left turns
    assert top.demand.flow_scale["east"] > 1.0 and top.demand.flow_scale["west"] > 1.0
    assert top.demand.turns.left > base.demand.turns.left
    assert top.sensing.latency_steps > 0 and top.sensing.dropout_prob > base.sensing.dropout_prob
    assert top.network.signals.cycle_s < base.network.signals.cycle_s
    assert top.network.signals.yellow_s < base.network.signals.yellow_s
    # the ego's axis keeps its green share (at 0.35 its permissive left found no gap)
    assert top.network.signals.green_split == base.network.signals.green_split
    # geometry is untouched: only the signal program may change the network
    assert top.network.model_dump(exclude={"signals"}) == base.network.model_dump(
        exclude={"signals"}
    )


def test_sumo_tee_skewed_is_a_geometry_shift() -> None:
    cross = load_scenario(preset_path("sumo_cross"))
    tee = load_scenario(preset_path("sumo_tee_skewed"))
    assert tee.network.type is NetworkType.TEE
    assert abs(tee.network.skew_deg) >= 20
    assert tee.network.lanes != cross.network.lanes
    assert tee.network.signals.left is LeftTurn.PROTECTED
    assert tee.network.signals.cycle_s != cross.network.signals.cycle_s
    assert load_scenario(preset_path("sumo_tee_skewed"), 0.5).network.signals.left is (
        LeftTurn.PERMISSIVE
    )
