"""The highway-env backend: highway-env 1.12's intersection as a :class:`sim.worlds.base.World`."""

from sim.worlds.highway.world import EGO_ACCEL_LIMIT_MPS2, HighwayWorld

__all__ = ["EGO_ACCEL_LIMIT_MPS2", "HighwayWorld"]
