"""The highway-env backend of the :class:`~sim.worlds.base.World` protocol.

One :class:`HighwayWorld` owns one :class:`~sim.worlds.highway.env.SpecIntersectionEnv`
(rendering off: ``render_mode = None``, no pygame window).

- Step: one ``world.step`` is one ``env.step`` of ``episode.step_s`` (see
  :func:`sim.worlds.highway.env.frequencies`).
- Ego command: ``ego_accel_mps2`` is clamped to ``[-EGO_ACCEL_LIMIT_MPS2, +EGO_ACCEL_LIMIT_MPS2]``
  and sent as highway-env's ``ContinuousAction`` value ``a / EGO_ACCEL_LIMIT_MPS2`` in
  ``[-1, 1]`` (the action's ``acceleration_range`` is that symmetric interval, so highway-env's
  linear map gives back exactly ``a``). ``None`` means 0 (hold speed). The ego never reverses:
  braking at speed 0 holds it at rest.
- Warm-up: ``episode.warmup_s`` of traffic without the ego (highway-env's own dynamics,
  spawning included), then ``ego.depart_s`` more without it, then the ego is inserted on its
  approach ``ego.start_offset_m`` before the junction at ``ego.target_speed_mps`` (capped to
  the speed limit). ``reset`` returns the snapshot at the end of the warm-up (with the ego
  when ``depart_s = 0``); the ego is absent (``ego = -1``) until the snapshot at its departure.
- Time: ``t_s`` is simulation time since the start of the warm-up; the episode is ``done``
  once ``duration_s`` has elapsed after the warm-up.
- Snapshot: every vehicle within ``episode.radius_m`` of the junction centre, plus the ego.
  World frame as in :mod:`sim.worlds.highway.roadmap`. Ids are 1, 2, ... in spawn order, stable for
  an episode. Kinds: car, or truck for vehicles at least 7.5 m long. ``accel`` is the
  acceleration applied in the last physics sub-step. ``route_maneuver`` is the turn each
  vehicle's route makes at the junction.
- Collisions: highway-env only flags ``crashed``; vehicles newly crashed this step are paired
  with the nearest other newly crashed vehicle (an ego crash is paired with the vehicle it
  hit). The collider is the party closing faster toward the other.
"""

from __future__ import annotations

from types import TracebackType

import numpy as np

from scenarios.spec import NetworkType, Scenario
from sim.errors import SimError
from sim.types import KIND_INDEX, Collision, RoadMap, Snapshot
from sim.worlds.highway.env import SpecIntersectionEnv
from sim.worlds.highway.roadmap import build_road_map, to_world_heading, to_world_xy
from sim.worlds.highway.vehicles import TRUCK_MIN_LENGTH_M

EGO_ACCEL_LIMIT_MPS2 = 9.0
"""Largest ego acceleration/deceleration magnitude, m/s^2 (SUMO's default emergency decel)."""


def check_supported(scenario: Scenario) -> None:
    """Raise :class:`SimError` for network features highway-env's intersection cannot model."""
    net = scenario.network
    if net.type is not NetworkType.CROSS:
        raise SimError(
            f"network.type = {net.type.value!r} is not supported by the highway backend; "
            "expected 'cross' (highway-env has one 4-arm junction)"
        )
    if net.lanes != 1:
        raise SimError(
            f"network.lanes = {net.lanes} is not supported by the highway backend; expected 1"
        )


class HighwayWorld:
    """A :class:`~sim.worlds.base.World` running highway-env's intersection (see module doc)."""

    def __init__(self, scenario: Scenario) -> None:
        check_supported(scenario)
        self.scenario = scenario
        self.dt_s = scenario.episode.step_s
        self._env: SpecIntersectionEnv | None = SpecIntersectionEnv(scenario, EGO_ACCEL_LIMIT_MPS2)
        # The geometry is fixed by highway-env (the env already built its road in __init__).
        self._road_map = build_road_map(self._env.road.network, scenario)
        self._started = False
        self._step_index = 0
        self._warmup_steps = round(scenario.episode.warmup_s / self.dt_s)
        self._depart_step = self._warmup_steps + round(scenario.ego.depart_s / self.dt_s)
        self._end_step = self._warmup_steps + round(scenario.episode.duration_s / self.dt_s)
        self._crashed: set[int] = set()

    # --- World protocol -----------------------------------------------------------------
    @property
    def env(self) -> SpecIntersectionEnv:
        """The underlying highway-env environment (for benchmarks and tests)."""
        if self._env is None:
            raise SimError("the highway world is closed")
        return self._env

    @property
    def road_map(self) -> RoadMap:
        """The static road (the same for every seed; available from construction)."""
        return self._road_map

    @property
    def done(self) -> bool:
        return self._step_index >= self._end_step

    def reset(self, seed: int) -> Snapshot:
        env = self.env
        env.reset(seed=int(seed))
        self._started = True
        self._step_index = 0
        self._crashed = set()
        while self._step_index < self._warmup_steps:
            self._advance(None)
        self._maybe_depart()
        self._new_collisions()  # crashes during the warm-up are not reported
        return self._snapshot(())

    def step(self, ego_accel_mps2: float | None = None) -> Snapshot:
        if not self._started:
            raise SimError("step() called before reset()")
        if self.done:
            raise SimError(
                f"the episode is over (t = {self._step_index * self.dt_s:.1f} s); call reset(seed)"
            )
        self._advance(ego_accel_mps2)
        return self._snapshot(self._new_collisions())

    def close(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None

    def __enter__(self) -> HighwayWorld:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # --- internals ----------------------------------------------------------------------
    def _advance(self, ego_accel_mps2: float | None) -> None:
        env = self.env
        if env.vehicle is None:
            env.advance_without_ego()
        else:
            env.step(self.action_of(ego_accel_mps2))
        self._step_index += 1
        self._maybe_depart()

    def _maybe_depart(self) -> None:
        """Insert the ego once its departure time is reached (it is in that step's snapshot)."""
        env = self.env
        if (
            self.scenario.ego.enabled
            and env.vehicle is None
            and self._step_index >= self._depart_step
        ):
            env.insert_ego()

    @staticmethod
    def action_of(ego_accel_mps2: float | None) -> np.ndarray:
        """highway-env's ``(1,)`` ContinuousAction value for an ego acceleration in m/s^2."""
        accel = 0.0 if ego_accel_mps2 is None else float(ego_accel_mps2)
        if not np.isfinite(accel):
            raise SimError(f"ego acceleration must be a finite number, got {ego_accel_mps2!r}")
        accel = float(np.clip(accel, -EGO_ACCEL_LIMIT_MPS2, EGO_ACCEL_LIMIT_MPS2))
        return np.array([accel / EGO_ACCEL_LIMIT_MPS2], dtype=np.float64)

    def _new_collisions(self) -> tuple[Collision, ...]:
        env = self.env
        fresh = [v for v in env.road.vehicles if v.crashed and v.pg_id not in self._crashed]
        if not fresh:
            return ()
        crashed_all = [v for v in env.road.vehicles if v.crashed]
        self._crashed.update(v.pg_id for v in fresh)
        ego = env.vehicle
        # The ego first, so its crash is paired with whoever it hit.
        fresh.sort(key=lambda v: (v is not ego, v.pg_id))
        done: set[int] = set()
        out: list[Collision] = []
        for v in fresh:
            if v.pg_id in done:
                continue
            others = [o for o in crashed_all if o is not v and o.pg_id not in done]
            if not others:
                continue
            other = min(others, key=lambda o: float(np.linalg.norm(o.position - v.position)))
            collider, victim = _collider_first(v, other)
            done.update((v.pg_id, other.pg_id))
            out.append(
                Collision(
                    collider=collider.pg_id,
                    victim=victim.pg_id,
                    kind="vehicle",
                    collider_kind=_kind_name(collider),
                    victim_kind=_kind_name(victim),
                )
            )
        return tuple(out)

    def _snapshot(self, collisions: tuple[Collision, ...]) -> Snapshot:
        env = self.env
        ego = env.vehicle
        radius = self.scenario.episode.radius_m
        vehicles = [
            v
            for v in env.road.vehicles
            if v is ego or float(np.hypot(v.position[0], v.position[1])) <= radius
        ]
        n = len(vehicles)
        raw_xy = np.array([v.position for v in vehicles], dtype=np.float64).reshape(n, 2)
        length = np.array([v.LENGTH for v in vehicles], dtype=np.float64)
        kind = np.where(length >= TRUCK_MIN_LENGTH_M, KIND_INDEX["truck"], KIND_INDEX["car"])
        return Snapshot(
            t_s=round(self._step_index * self.dt_s, 9),
            ids=np.array([v.pg_id for v in vehicles], dtype=np.int64),
            kind=kind.astype(np.int64),
            xy=to_world_xy(raw_xy),
            heading=to_world_heading(np.array([v.heading for v in vehicles], dtype=np.float64)),
            speed=np.array([max(float(v.speed), 0.0) for v in vehicles], dtype=np.float64),
            accel=np.array([float(v.action["acceleration"]) for v in vehicles], dtype=np.float64),
            size=np.stack([length, np.array([v.WIDTH for v in vehicles], dtype=np.float64)], 1)
            if n
            else np.zeros((0, 2)),
            ego=next((i for i, v in enumerate(vehicles) if v is ego), -1),
            route_maneuver=np.array([v.pg_maneuver for v in vehicles], dtype=np.int64),
            collisions=collisions,
        )


def _kind_name(vehicle) -> str:
    return "truck" if vehicle.LENGTH >= TRUCK_MIN_LENGTH_M else "car"


def _collider_first(a, b) -> tuple:
    """``(collider, victim)``: the one whose velocity closes faster on the other."""
    towards_b = b.position - a.position
    closing_a = float(np.dot(a.velocity, towards_b))
    closing_b = float(np.dot(b.velocity, -towards_b))
    return (a, b) if closing_a >= closing_b else (b, a)
