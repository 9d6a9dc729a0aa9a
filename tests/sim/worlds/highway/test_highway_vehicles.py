"""Per-vehicle IDM/MOBIL parameters follow the spec and never leak into class constants."""

from __future__ import annotations

import numpy as np
from highway_env.vehicle.behavior import IDMVehicle

from scenarios.spec import Behavior, Scenario
from sim.worlds.highway import HighwayWorld
from sim.worlds.highway.vehicles import SpecVehicle, draw_behavior

CLASS_CONSTANTS = (
    "TIME_WANTED",
    "COMFORT_ACC_MAX",
    "COMFORT_ACC_MIN",
    "DISTANCE_WANTED",
    "ACC_MAX",
    "POLITENESS",
    "LANE_CHANGE_MAX_BRAKING_IMPOSED",
)


def _constants() -> dict[str, float]:
    return {
        name: getattr(cls, name) for cls in (IDMVehicle, SpecVehicle) for name in CLASS_CONSTANTS
    }


def _vehicles(world: HighwayWorld, seed: int) -> list[SpecVehicle]:
    world.reset(seed)
    for _ in range(30):
        world.step(0.0)
    return [v for v in world.env.road.vehicles if isinstance(v, SpecVehicle)]


def test_parameters_follow_the_spec_per_vehicle_and_do_not_leak_between_worlds():
    before = _constants()
    calm = Behavior(
        tau_s=1.5,
        accel_mps2=2.0,
        decel_mps2=4.0,
        min_gap_m=3.0,
        speed_factor_mean=1.0,
        speed_factor_dev=0.05,
        lc_assertive=0.5,
    )
    wild = Behavior(
        tau_s=0.5,
        accel_mps2=4.0,
        decel_mps2=6.0,
        min_gap_m=1.0,
        speed_factor_mean=1.3,
        speed_factor_dev=0.3,
        lc_assertive=2.0,
        jm_ignore_foe_prob=1.0,
    )
    episode = {"warmup_s": 10.0, "duration_s": 5.0}
    network = {"speed_limit_mps": 10.0}
    with (
        HighwayWorld(
            Scenario(backend="highway", behavior=calm, episode=episode, network=network)
        ) as calm_world,
        HighwayWorld(
            Scenario(backend="highway", behavior=wild, episode=episode, network=network)
        ) as wild_world,
    ):
        calm_v = _vehicles(calm_world, 3)
        wild_v = _vehicles(wild_world, 3)
        calm_again = _vehicles(calm_world, 4)  # after the wild world ran in the same process
    assert len(calm_v) >= 3 and len(wild_v) >= 3
    for v in calm_v + calm_again:
        assert (v.TIME_WANTED, v.COMFORT_ACC_MAX, v.COMFORT_ACC_MIN) == (1.5, 2.0, -4.0)
        assert v.DISTANCE_WANTED == 3.0 + v.LENGTH and v.POLITENESS == 0.75
        assert not v.reckless and 0.9 * 10.0 - 1e-9 <= v.cruise_speed <= 1.1 * 10.0 + 1e-9
    for v in wild_v:
        assert (v.TIME_WANTED, v.COMFORT_ACC_MAX, v.COMFORT_ACC_MIN) == (0.5, 4.0, -6.0)
        assert v.DISTANCE_WANTED == 1.0 + v.LENGTH and v.POLITENESS == 0.0
        assert v.reckless and v.ACC_MAX == 6.0
    wild_speeds = np.array([v.cruise_speed for v in wild_v])
    assert np.ptp(wild_speeds) > 0.0  # drawn per vehicle, not shared
    assert _constants() == before


def test_draw_behavior_speed_factor_distribution_and_reckless_share():
    rng = np.random.default_rng(0)
    spec = Behavior(
        speed_factor_mean=1.1,
        speed_factor_dev=0.2,
        jm_ignore_foe_prob=0.2,
        jm_ignore_junction_foe_prob=0.5,
    )
    draws = [draw_behavior(spec, 10.0, 5.0, rng) for _ in range(4000)]
    factors = np.array([d.cruise_speed_mps for d in draws]) / 10.0
    assert abs(factors.mean() - 1.1) < 0.02 and 0.15 < factors.std() < 0.2  # truncated at 2 dev
    assert factors.min() >= 0.7 - 1e-9 and factors.max() <= 1.5 + 1e-9
    share = np.mean([d.reckless for d in draws])
    assert abs(share - (1 - 0.8 * 0.5)) < 0.03


def test_reckless_vehicles_ignore_yield_orders_and_careful_ones_obey():
    world = HighwayWorld(
        Scenario(
            backend="highway",
            episode={"warmup_s": 4.0, "duration_s": 1.0},
            demand={"flow_vph": 800.0},
        )
    )
    world.reset(0)
    vehicles = [v for v in world.env.road.vehicles if isinstance(v, SpecVehicle)]
    assert len(vehicles) >= 2
    careful, reckless = vehicles[0], vehicles[1]
    reckless.reckless = True
    careful.reckless = False
    for v in (careful, reckless):
        v.is_yielding = True  # what RegulatedRoad sets on the vehicle that must give way
        v.act()
    assert careful.target_speed == 0.0
    assert reckless.target_speed == reckless.cruise_speed
    world.close()
