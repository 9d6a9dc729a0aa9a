"""The one seeding rule of an episode: every random stream is derived from the episode seed.

An episode of ``(scenario, level, seed)`` draws from three streams:

- ``world``: the simulator's own generator (SUMO's ``--seed``, highway-env's ``reset(seed)``)
  is seeded with the episode seed itself (:func:`world_seed`);
- ``sensing``: the sensing model's noise and dropout, :func:`episode_rng` ``(seed, "sensing")``;
- ``random_policy``: the ``random:RATE`` policy's coin, :func:`episode_rng`
  ``(seed, "random_policy")``.

The conformal gate calibration draws its one step per calibration episode from a fourth,
``conformal_draw`` (:mod:`sim.experiments.gate_conformal`); it does not touch the episode.

Each numpy stream is ``default_rng(SeedSequence([seed, *STREAM_KEYS[stream]]))``: distinct
keys give independent streams, and the same ``(seed, stream)`` gives the same draws in
``predguard run``, ``sweep``, ``calibrate-gate`` and ``collect`` alike, which all drive the
episode through :func:`sim.loop.closed_loop.run_episode`.
"""

from __future__ import annotations

import numpy as np

STREAM_KEYS: dict[str, tuple[int, ...]] = {
    "sensing": (),  # = default_rng(seed): the closed loop's sensing draws since the start
    "random_policy": (0x5EED,),
    "conformal_draw": (0xC0F0,),
}
"""Entropy appended to the episode seed per stream (keep them distinct)."""


def episode_rng(seed: int, stream: str) -> np.random.Generator:
    """A fresh generator of ``stream`` (a key of :data:`STREAM_KEYS`) for episode ``seed``.

    Raises:
        KeyError: an unknown stream (a programming error, not user input).
    """
    if stream not in STREAM_KEYS:
        raise KeyError(f"unknown random stream {stream!r}; known: {', '.join(STREAM_KEYS)}")
    return np.random.default_rng(np.random.SeedSequence([int(seed), *STREAM_KEYS[stream]]))


def world_seed(seed: int) -> int:
    """The seed handed to the world's simulator for episode ``seed`` (the seed itself)."""
    return int(seed)
