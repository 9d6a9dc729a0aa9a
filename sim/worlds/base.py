"""The ``World`` protocol every simulator backend implements, and the factory that picks one.

A world owns one simulator instance. ``reset(seed)`` starts an episode of the scenario it
was built from (warm-up included) and returns the first ground-truth :class:`Snapshot`;
``step(ego_accel_mps2)`` advances one ``dt_s`` with the ego's commanded longitudinal
acceleration (ignored when the scenario has no ego) and returns the next one. Ground truth
only: the sensing model (``sim/perception/sensing.py``) makes what predictors and planners observe.
"""

from __future__ import annotations

from types import TracebackType
from typing import Protocol, runtime_checkable

from scenarios.spec import Backend, Scenario
from sim.types import RoadMap, Snapshot


@runtime_checkable
class World(Protocol):
    """A simulator of one scenario, stepped at ``dt_s`` (ground truth out)."""

    scenario: Scenario
    dt_s: float

    @property
    def road_map(self) -> RoadMap:
        """The static road of the current episode (valid after ``reset``)."""
        ...

    @property
    def done(self) -> bool:
        """True once the episode's duration has elapsed or the simulation has ended."""
        ...

    def reset(self, seed: int) -> Snapshot:
        """Start a new episode with ``seed`` (warm-up included); the first snapshot."""
        ...

    def step(self, ego_accel_mps2: float | None = None) -> Snapshot:
        """Advance ``dt_s`` seconds with the ego's commanded acceleration (m/s^2)."""
        ...

    def close(self) -> None:
        """Release the simulator; idempotent."""
        ...

    def __enter__(self) -> World: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


def make_world(scenario: Scenario) -> World:
    """The world for ``scenario.backend`` (imported lazily: each backend is heavy)."""
    if scenario.backend is Backend.SUMO:
        from sim.worlds.sumo.world import SumoWorld

        return SumoWorld(scenario)
    if scenario.backend is Backend.HIGHWAY:
        from sim.worlds.highway.world import HighwayWorld

        return HighwayWorld(scenario)
    raise ValueError(f"unknown backend {scenario.backend!r}")
