"""The closed loop as gymnasium environments (registered when ``sim`` is imported).

- ``predguard/Intersection-v0``: :class:`~sim.envs.intersection.IntersectionEnv` on any
  scenario (default the SUMO preset ``sumo_cross``): ``gymnasium.make(id, scenario=...,
  shift=..., shift_axes=...)`` and the other keyword arguments of ``IntersectionEnv``.
- ``predguard/HighwayIntersection-v0``: the same on the ``highway_intersection`` preset
  (highway-env).

Observation: :mod:`sim.envs.observation`; wrappers (the gate, the recording):
:mod:`sim.envs.wrappers`. This module imports nothing heavy: the environment classes load
the loop on first use.
"""

from __future__ import annotations

ENV_IDS = ("predguard/Intersection-v0", "predguard/HighwayIntersection-v0")


def register_envs() -> None:
    """Register the predguard environments with gymnasium (idempotent)."""
    import gymnasium

    entry = "sim.envs.intersection:IntersectionEnv"
    defaults = {ENV_IDS[0]: {}, ENV_IDS[1]: {"scenario": "highway_intersection"}}
    for env_id, kwargs in defaults.items():
        if env_id not in gymnasium.registry:
            # the scenario's own time limit truncates: no TimeLimit wrapper on top
            gymnasium.register(env_id, entry_point=entry, kwargs=kwargs, disable_env_checker=False)
