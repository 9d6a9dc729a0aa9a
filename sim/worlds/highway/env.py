"""highway-env's intersection, configured from a :class:`~scenarios.spec.Scenario`.

:class:`SpecIntersectionEnv` subclasses ``IntersectionEnv`` (highway-env 1.12) and keeps its
road, priority rules (``RegulatedRoad``) and stepping, but replaces how traffic is made:

- Timing: ``policy_frequency = 1 / episode.step_s`` so one ``env.step`` advances exactly one
  world step; ``simulation_frequency = policy_frequency * ceil(0.1 / step_s)`` sub-steps
  (at least 10 Hz physics; 1 sub-step at the default 0.1 s).
- Demand: each ``env.step`` every approach spawns a vehicle with probability
  ``p = flow_vph * scale * motor_share / 3600 * step_s`` (a Bernoulli process at the
  spec's flow), rejected like highway-env's own spawner when another vehicle is within
  15 m. ``motor_share = car + truck + bus + motorcycle`` of ``demand.mix``: highway-env has
  no bicycles or pedestrians. Trucks and buses become 10 m x 2.5 m vehicles (reported as
  trucks), motorcycles become cars. Turns follow ``demand.turns``.
- Behaviour: every vehicle is a :class:`~sim.worlds.highway.vehicles.SpecVehicle` with its own
  parameters drawn from a generator seeded by ``reset(seed)``; class constants are never
  touched.
- The ego (an :class:`~sim.worlds.highway.vehicles.EgoVehicle`) is inserted by the world with
  :meth:`insert_ego` (after the warm-up and ``ego.depart_s``); until then the env has no
  controlled vehicle and is advanced with :meth:`advance_without_ego`.
- Crashed non-ego vehicles are removed ``CRASH_CLEAR_S`` after their crash (as SUMO removes
  colliders), so wrecks do not block the junction for the rest of a long episode.

Fixed by highway-env: a 4-arm, 1-lane-per-approach, priority-controlled junction (east-west
has the right of way), 100 m approaches, no signals or crossings.
"""

from __future__ import annotations

import math

import numpy as np
from highway_env.envs.intersection_env import IntersectionEnv
from highway_env.road.lane import AbstractLane

from predictors.base import MANEUVERS
from scenarios.spec import Approach, Scenario, Turn
from sim.worlds.highway.vehicles import (
    TRUCK_LENGTH_M,
    TRUCK_WIDTH_M,
    EgoVehicle,
    SpecVehicle,
    draw_behavior,
    set_size,
)

CORNER_OF_APPROACH: dict[Approach, int] = {
    Approach.SOUTH: 0,
    Approach.WEST: 1,
    Approach.NORTH: 2,
    Approach.EAST: 3,
}
"""highway-env's node index of each approach (``o0`` is south, ``o1`` west, ...)."""

TURN_OFFSET: dict[Turn, int] = {Turn.LEFT: 1, Turn.STRAIGHT: 2, Turn.RIGHT: 3}
"""Exit corner = (entry corner + offset) % 4 in highway-env's road."""

MANEUVER_OF_OFFSET: dict[int, int] = {
    TURN_OFFSET[t]: MANEUVERS.index(t.value) for t in (Turn.LEFT, Turn.STRAIGHT, Turn.RIGHT)
}

SPAWN_CLEARANCE_M = 15.0
EGO_CLEARANCE_M = 12.0
CRASH_CLEAR_S = 3.0
MIN_PHYSICS_HZ = 10


def frequencies(step_s: float) -> tuple[int, int]:
    """``(policy_frequency, simulation_frequency)`` in Hz so that one env.step is ``step_s``."""
    policy_hz = round(1.0 / step_s)
    if abs(policy_hz * step_s - 1.0) > 1e-9:
        raise ValueError(f"episode.step_s = {step_s} is not 1/n s, as highway-env needs")
    substeps = max(1, math.ceil(MIN_PHYSICS_HZ / policy_hz - 1e-9))
    return policy_hz, policy_hz * substeps


def env_config(scenario: Scenario, accel_limit_mps2: float) -> dict:
    """The highway-env config dict for ``scenario`` (the only place such a dict is made)."""
    policy_hz, sim_hz = frequencies(scenario.episode.step_s)
    return {
        # Observations are not used by the world; the cheapest type keeps env.step lean.
        "observation": {"type": "AttributesObservation", "attributes": ["time"]},
        "action": {
            "type": "ContinuousAction",
            "longitudinal": True,
            "lateral": False,
            "acceleration_range": (-accel_limit_mps2, accel_limit_mps2),
            "clip": True,
        },
        "policy_frequency": policy_hz,
        "simulation_frequency": sim_hz,
        "duration": scenario.episode.warmup_s + scenario.episode.duration_s,
        "controlled_vehicles": 0,
        "initial_vehicle_count": 0,
        "spawn_probability": 0.0,
        "offscreen_rendering": True,
        "real_time_rendering": False,
        "show_trajectories": False,
    }


class SpecIntersectionEnv(IntersectionEnv):
    """highway-env's intersection with spec-driven demand, behaviour and ego (see module doc)."""

    def __init__(self, scenario: Scenario, accel_limit_mps2: float) -> None:
        self.scenario = scenario
        self._behavior_rng = np.random.default_rng(0)
        self._next_id = 0
        super().__init__(config=env_config(scenario, accel_limit_mps2), render_mode=None)

    # --- seeding and episode set-up -----------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        # A second stream for behaviour draws, so they do not shift the spawn sequence.
        self._behavior_rng = np.random.default_rng(None if seed is None else [seed, 0x4857])
        self._next_id = 0
        return super().reset(seed=seed, options=options)

    def _reset(self) -> None:
        self._make_road()
        limit = self.scenario.network.speed_limit_mps
        for lane in self.road.network.lanes_list():
            lane.speed_limit = limit
        self.controlled_vehicles = []
        self._populate()

    def _populate(self) -> None:
        """Seed each approach every 20 m at the flow's density; the warm-up does the rest."""
        limit = self.scenario.network.speed_limit_mps
        for approach, corner in CORNER_OF_APPROACH.items():
            per_s = self._vehicle_rate_per_s(approach)
            p_here = min(1.0, per_s * 20.0 / max(limit, 1.0))
            for longitudinal in (10.0, 30.0, 50.0, 70.0, 90.0):
                if self.np_random.uniform() < p_here:
                    self._spawn_on(corner, longitudinal)

    def _vehicle_rate_per_s(self, approach: Approach) -> float:
        mix = self.scenario.demand.mix
        motor_share = mix.car + mix.truck + mix.bus + mix.motorcycle
        return self.scenario.demand.approach_flow_vph(approach) * motor_share / 3600.0

    # --- traffic ------------------------------------------------------------------------
    def _spawn_vehicle(self, *args, **kwargs) -> None:
        """Called once per env.step by ``IntersectionEnv.step``: one Bernoulli per approach."""
        step_s = 1.0 / self.config["policy_frequency"]
        for approach, corner in CORNER_OF_APPROACH.items():
            p = min(1.0, self._vehicle_rate_per_s(approach) * step_s)
            if p > 0.0 and self.np_random.uniform() < p:
                self._spawn_on(corner, 5.0 + self.np_random.normal())

    def _spawn_on(self, corner: int, longitudinal: float) -> SpecVehicle | None:
        demand = self.scenario.demand
        turns = demand.turns
        turn = (Turn.STRAIGHT, Turn.LEFT, Turn.RIGHT)[
            int(self.np_random.choice(3, p=[turns.straight, turns.left, turns.right]))
        ]
        mix = demand.mix
        motor = mix.car + mix.truck + mix.bus + mix.motorcycle
        is_truck = motor > 0 and self.np_random.uniform() < (mix.truck + mix.bus) / motor
        lane_index = (f"o{corner}", f"ir{corner}", 0)
        vehicle = SpecVehicle.make_on_lane(self.road, lane_index, longitudinal=longitudinal)
        for other in self.road.vehicles:
            if np.linalg.norm(other.position - vehicle.position) < SPAWN_CLEARANCE_M:
                return None
        if is_truck:
            set_size(vehicle, TRUCK_LENGTH_M, TRUCK_WIDTH_M)
        limit = self.scenario.network.speed_limit_mps
        params = draw_behavior(self.scenario.behavior, limit, vehicle.LENGTH, self._behavior_rng)
        vehicle.apply(params, self._behavior_rng)
        vehicle.speed = 0.8 * params.cruise_speed_mps
        vehicle.substep_s = 1.0 / self.config["simulation_frequency"]
        vehicle.randomize_behavior()
        offset = TURN_OFFSET[turn]
        vehicle.plan_route_to(f"o{(corner + offset) % 4}")
        vehicle.pg_maneuver = MANEUVER_OF_OFFSET[offset]
        vehicle.pg_id = self._take_id()
        self.road.vehicles.append(vehicle)
        return vehicle

    def _take_id(self) -> int:
        self._next_id += 1
        return self._next_id

    def _clear_vehicles(self) -> None:
        super()._clear_vehicles()
        now = self.time
        kept = []
        for v in self.road.vehicles:
            if v.crashed and v not in self.controlled_vehicles:
                if getattr(v, "crashed_at_s", None) is None:
                    v.crashed_at_s = now
                elif now - v.crashed_at_s >= CRASH_CLEAR_S:
                    continue
            kept.append(v)
        self.road.vehicles = kept

    def advance_without_ego(self) -> None:
        """One env step of traffic when there is no controlled vehicle (warm-up, pre-departure)."""
        self.time += 1.0 / self.config["policy_frequency"]
        frames = int(self.config["simulation_frequency"] // self.config["policy_frequency"])
        for _ in range(frames):
            self.road.act()
            self.road.step(1.0 / self.config["simulation_frequency"])
            self.steps += 1
        self._clear_vehicles()
        self._spawn_vehicle()

    # --- the ego ------------------------------------------------------------------------
    def ego_lane_indices(self) -> list[tuple[str, str, int]]:
        """The ego's lanes: approach, turn through the junction, exit."""
        ego = self.scenario.ego
        corner = CORNER_OF_APPROACH[ego.approach]
        exit_corner = (corner + TURN_OFFSET[ego.turn]) % 4
        return [
            (f"o{corner}", f"ir{corner}", 0),
            (f"ir{corner}", f"il{exit_corner}", 0),
            (f"il{exit_corner}", f"o{exit_corner}", 0),
        ]

    def ego_start_longitudinal_m(self) -> float:
        lane = self.road.network.get_lane(self.ego_lane_indices()[0])
        return float(max(0.0, lane.length - self.scenario.ego.start_offset_m))

    def insert_ego(self) -> EgoVehicle:
        """Put the ego on its approach ``ego.start_offset_m`` before the junction, at its speed."""
        ego_spec = self.scenario.ego
        approach, _, exit_lane = self.ego_lane_indices()
        lane = self.road.network.get_lane(approach)
        s = self.ego_start_longitudinal_m()
        speed = min(ego_spec.target_speed_mps, self.scenario.network.speed_limit_mps)
        ego = EgoVehicle(self.road, lane.position(s, 0.0), lane.heading_at(s), speed)
        ego.plan_route_to(exit_lane[1])
        ego.pg_id = self._take_id()
        ego.pg_maneuver = MANEUVERS.index(ego_spec.turn.value)
        ego.substep_s = 1.0 / self.config["simulation_frequency"]
        # Like highway-env's own ego placement: clear vehicles that would overlap at t = 0.
        self.road.vehicles = [
            v
            for v in self.road.vehicles
            if np.linalg.norm(v.position - ego.position) >= EGO_CLEARANCE_M
        ]
        self.road.vehicles.append(ego)
        self.controlled_vehicles = [ego]
        return ego

    def _info(self, obs, action=None) -> dict:
        # AbstractEnv.reset asks for info before the world inserts the ego.
        return {} if self.vehicle is None else super()._info(obs, action)


LANE_WIDTH_M = AbstractLane.DEFAULT_WIDTH
