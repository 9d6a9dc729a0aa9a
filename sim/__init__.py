"""sim package: the closed loop and everything around it.

Importing it registers the gymnasium environments ``predguard/Intersection-v0`` and
``predguard/HighwayIntersection-v0`` (string entry points: nothing of the loop is imported
until one is made; :mod:`sim.envs`).
"""

from sim.envs import register_envs

register_envs()
