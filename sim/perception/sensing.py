"""The sensing model: what the ego perceives of the ground truth (noise, dropout, latency).

Predictors and planners see only observed snapshots; metrics, labels and futures always use
the ground truth, which this module never modifies (every observed array is a new array).

Per step and per observed agent (the ego excepted):

- position noise: ``N(0, pos_noise_std_m^2)`` added to x and y independently, metres;
- heading noise: ``N(0, heading_noise_std_rad^2)`` added and wrapped to ``[-pi, pi)``;
- dropout: with probability ``dropout_prob`` the agent is absent from the observed snapshot.

The ego's own state comes from its localisation, not from perception: it is never dropped and
never noised. Latency delays the whole snapshot: ``observe`` returns the snapshot perceived
``latency_steps`` steps ago, carrying that time's ``t_s``; until that many steps have been
seen it returns the oldest one it has.

The model draws only from its own :class:`numpy.random.Generator`, always the same number of
variates per agent, so the draws of one seed do not depend on the noise levels.
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace

import numpy as np

from scenarios.spec import Sensing
from sim.geometry.route import wrap_angle
from sim.types import Snapshot


class SensingModel:
    """Turns ground-truth snapshots into observed ones.

    Args:
        sensing: the scenario's sensing section.
        dt_s: the world's step, seconds (latency is counted in steps of it).
        seed: seed of the model's own random generator.

    Example:
        >>> import numpy as np
        >>> from scenarios.spec import Sensing
        >>> from sim.types import Snapshot
        >>> truth = Snapshot(t_s=1.0, ids=np.array([7, 8]), kind=np.array([0, 5]),
        ...     xy=np.zeros((2, 2)), heading=np.zeros(2), speed=np.ones(2),
        ...     accel=np.zeros(2), size=np.ones((2, 2)), ego=0)
        >>> model = SensingModel(Sensing(pos_noise_std_m=0.5), dt_s=0.1, seed=0)
        >>> seen = model.observe(truth)
        >>> bool(seen.xy[0, 0] == 0.0), bool(seen.xy[1, 0] != 0.0), bool(truth.xy[1, 0] == 0.0)
        (True, True, True)
    """

    def __init__(self, sensing: Sensing, dt_s: float, seed: int = 0) -> None:
        if dt_s <= 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        self.sensing = sensing
        self.dt_s = float(dt_s)
        self._delay: deque[Snapshot] = deque(maxlen=sensing.latency_steps + 1)
        self._rng = np.random.default_rng(seed)

    @property
    def is_perfect(self) -> bool:
        """True when the model changes nothing (no noise, dropout or latency)."""
        s = self.sensing
        return (
            s.pos_noise_std_m == 0.0
            and s.heading_noise_std_rad == 0.0
            and s.dropout_prob == 0.0
            and s.latency_steps == 0
        )

    def reset(self, seed: int | np.random.Generator) -> None:
        """Start a new episode: fresh generator from ``seed`` (a generator is used as it is,
        e.g. the episode's sensing stream :func:`sim.seeding.episode_rng`), empty latency
        buffer."""
        self._rng = np.random.default_rng(seed)
        self._delay.clear()

    def observe(self, truth: Snapshot) -> Snapshot:
        """The observed snapshot for this step (perceived ``latency_steps`` steps ago)."""
        self._delay.append(self._perceive(truth))
        return self._delay[0]

    def _perceive(self, truth: Snapshot) -> Snapshot:
        n = truth.num_agents
        s = self.sensing
        noise = self._rng.standard_normal((n, 3))  # x, y, heading
        keep_draw = self._rng.random(n)
        others = np.ones(n, dtype=bool)
        if truth.ego >= 0:
            others[truth.ego] = False
        xy = truth.xy + noise[:, :2] * (s.pos_noise_std_m * others)[:, None]
        heading = wrap_angle(truth.heading + noise[:, 2] * (s.heading_noise_std_rad * others))
        keep = ~others | (keep_draw >= s.dropout_prob)
        if keep.all():
            rows = slice(None)
            ego = truth.ego
        else:
            rows = np.flatnonzero(keep)
            ego = int(np.count_nonzero(keep[: truth.ego])) if truth.ego >= 0 else -1
        route = truth.route_maneuver
        return replace(
            truth,
            ids=truth.ids[rows].copy(),
            kind=truth.kind[rows].copy(),
            xy=xy[rows],
            heading=heading[rows],
            speed=truth.speed[rows].copy(),
            accel=truth.accel[rows].copy(),
            size=truth.size[rows].copy(),
            ego=ego,
            route_maneuver=None if route is None else route[rows].copy(),
        )
