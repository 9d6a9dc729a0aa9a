"""The observation of the predguard environments: its space and how one is built from a step.

An observation is a :class:`gymnasium.spaces.Dict` of float32 boxes (every value clipped into
its box, so an observation is always inside the space):

``ego`` ``(len(EGO_FEATURES),)``, the ego's own state (never noised: localisation, not
perception):

- ``speed_mps`` [0, 40], ``accel_mps2`` [-10, 10] (ground truth of the last step);
- ``route_progress`` [0, 1]: the front bumper's arc length along the route over the
  distance to the junction exit (1 = the route is complete, see below);
- ``stop_line_m`` [-100, 200]: distance from the front bumper to the stop line along the
  route (negative once past it; 200 when the approach has no stop line);
- ``junction_exit_m`` [-100, 200]: distance from the front bumper to the end of the junction
  (its last conflict zone, as the episode metrics define ``crossed``);
- ``target_speed_mps`` [0, 40]: the scenario's cruise speed; ``gate_fallback`` {0, 1}: the
  loop's policy fell back at this step (the gate's decision, see :mod:`sim.envs.wrappers`).

``signal`` ``(len(SIGNAL_STATES),)``: one-hot of the signal ahead of the ego on its lane
(SUMO letters; ``none`` when there is none, always on highway-env).

``agents`` ``(n_agents, len(AGENT_FEATURES))``: the nearest ``n_agents`` observed road users
(the tracker's tracks by default), nearest first, zero rows after the last one:

- ``x_m``, ``y_m`` [-200, 200]: position in the ego frame (origin at the ego's centre, x along
  its heading, y to its left); ``cos_dh``, ``sin_dh``: heading relative to the ego's;
- ``vx_mps``, ``vy_mps`` [-60, 60]: velocity relative to the ego's, in the ego frame;
- ``length_m``, ``width_m`` [0, 30];
- ``kind_<k>`` {0, 1} for each of :data:`predictors.base.KINDS` (one-hot);
- ``p_<m>`` [0, 1] for each of :data:`predictors.base.MANEUVERS`: the ensemble-mean
  maneuver probabilities (zero without a valid prediction);
- ``predicted`` {0, 1}: the agent has a valid prediction this step (agents farther than the
  loop's ``predict_radius_m`` have none); ``relevant`` {0, 1}: the gate counts it (its
  prediction comes near the ego's route ahead, :func:`sim.gating.gate.relevant_agents`);
- ``score_<name>`` [0, 1e3] for each requested uncertainty score (default ``TE``, ``MI``,
  ``FPE_z``; higher = more uncertain; zero without a prediction, the score's fail-safe
  maximum for an invalid one).

``agent_mask`` ``(n_agents,)`` {0, 1}: 1 for a row that holds an agent.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from predictors.base import KINDS, MANEUVERS
from sim.errors import SimError
from sim.geometry.route import JUNCTION_RADIUS_M, Route, junction_span
from sim.loop.step_view import StepView
from sim.types import RoadMap

EGO_FEATURES = (
    "speed_mps",
    "accel_mps2",
    "route_progress",
    "stop_line_m",
    "junction_exit_m",
    "target_speed_mps",
    "gate_fallback",
)
SIGNAL_STATES = ("G", "g", "y", "r", "u", "s", "o", "none")
"""SUMO's signal letters (priority green, green, yellow, red, red-yellow, stop-then-go, off)
and ``none``; the upper-case variants ``Y``, ``R``, ``O`` count as their lower-case state."""
_SIGNAL_ALIASES = {"Y": "y", "R": "r", "O": "o", "": "none"}
AGENT_BASE = ("x_m", "y_m", "cos_dh", "sin_dh", "vx_mps", "vy_mps", "length_m", "width_m")
DEFAULT_SCORES = ("TE", "MI", "FPE_z")
NO_STOP_LINE_M = 200.0  # the stop_line_m of an approach without a stop line (the box's top)
SCORE_MAX = 1e3

_EGO_BOUNDS = {
    "speed_mps": (0.0, 40.0),
    "accel_mps2": (-10.0, 10.0),
    "route_progress": (0.0, 1.0),
    "stop_line_m": (-100.0, NO_STOP_LINE_M),
    "junction_exit_m": (-100.0, 200.0),
    "target_speed_mps": (0.0, 40.0),
    "gate_fallback": (0.0, 1.0),
}


def agent_features(score_names: Sequence[str]) -> tuple[str, ...]:
    """The names of the ``agents`` columns for the given scores, in order."""
    return (
        *AGENT_BASE,
        *(f"kind_{k}" for k in KINDS),
        *(f"p_{m}" for m in MANEUVERS),
        "predicted",
        "relevant",
        *(f"score_{s}" for s in score_names),
    )


def _agent_bounds(names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = np.zeros(len(names)), np.ones(len(names))
    for i, name in enumerate(names):
        if name in ("x_m", "y_m"):
            lo[i], hi[i] = -200.0, 200.0
        elif name in ("cos_dh", "sin_dh"):
            lo[i] = -1.0
        elif name in ("vx_mps", "vy_mps"):
            lo[i], hi[i] = -60.0, 60.0
        elif name in ("length_m", "width_m"):
            hi[i] = 30.0
        elif name.startswith("score_"):
            hi[i] = SCORE_MAX
    return lo, hi


@dataclass(frozen=True)
class ObservationLayout:
    """The observation's shape: ``n_agents`` rows of :func:`agent_features` (``score_names``).

    Raises:
        SimError: ``n_agents < 1``.
    """

    n_agents: int = 8
    score_names: tuple[str, ...] = DEFAULT_SCORES

    def __post_init__(self) -> None:
        if self.n_agents < 1:
            raise SimError(f"n_agents must be at least 1, got {self.n_agents}")

    @property
    def agent_features(self) -> tuple[str, ...]:
        return agent_features(self.score_names)

    def space(self) -> spaces.Dict:
        """The observation space (see the module docstring)."""
        f32 = np.float32
        ego_lo = np.array([_EGO_BOUNDS[k][0] for k in EGO_FEATURES], f32)
        ego_hi = np.array([_EGO_BOUNDS[k][1] for k in EGO_FEATURES], f32)
        lo, hi = _agent_bounds(self.agent_features)
        shape = (self.n_agents, len(lo))
        return spaces.Dict(
            {
                "ego": spaces.Box(ego_lo, ego_hi, dtype=f32),
                "signal": spaces.Box(0.0, 1.0, (len(SIGNAL_STATES),), dtype=f32),
                "agents": spaces.Box(
                    np.broadcast_to(lo, shape).astype(f32),
                    np.broadcast_to(hi, shape).astype(f32),
                    dtype=f32,
                ),
                "agent_mask": spaces.Box(0.0, 1.0, (self.n_agents,), dtype=f32),
            }
        )


class RouteFrame:
    """The ego route's landmarks for one road map: the route, the stop line and the junction
    exit as arc lengths (metres), as the episode metrics measure them."""

    def __init__(self, road_map: RoadMap) -> None:
        if road_map.ego_route.shape[0] < 2:
            raise SimError("the environment needs an ego with a route (ego.enabled = true)")
        self.route = route = Route(road_map.ego_route)
        _, hi = junction_span(route, road_map, JUNCTION_RADIUS_M)
        self.exit_s_m = float(hi) if math.isfinite(hi) else route.length_m
        self.stop_s_m = float(road_map.ego_stop_s_m)

    def front_s(self, view: StepView) -> float:
        """Arc length (m) of the ego's front bumper (ground truth); NaN without an ego."""
        truth = view.truth
        if not truth.has_ego:
            return math.nan
        e = truth.ego
        return float(self.route.project(truth.xy[e])[0]) + 0.5 * float(truth.size[e, 0])


def build_observation(
    view: StepView, frame: RouteFrame, layout: ObservationLayout, target_speed_mps: float
) -> dict[str, np.ndarray]:
    """The observation of ``view`` (see the module docstring).

    Raises:
        SimError: no ego in the observed snapshot; a prediction whose modes are not the
            named maneuvers; a requested score missing from the step's scores.
    """
    obs = view.observed
    if not obs.has_ego:
        raise SimError("an observation needs the ego in the observed snapshot")
    space_lo_hi = _bounds_cache(layout)
    e = obs.ego
    ex, ey = obs.xy[e]
    eh = float(obs.heading[e])
    ev = float(obs.speed[e])

    # the ego row (its own state comes from the observed snapshot: never noised)
    front = float(frame.route.project(obs.xy[e])[0]) + 0.5 * float(obs.size[e, 0])
    stop = frame.stop_s_m - front if math.isfinite(frame.stop_s_m) else NO_STOP_LINE_M
    ego = np.array(
        [
            ev,
            float(obs.accel[e]),
            front / frame.exit_s_m if frame.exit_s_m > 0 else 1.0,
            stop,
            frame.exit_s_m - front,
            target_speed_mps,
            1.0 if view.gate.fallback else 0.0,
        ]
    )

    signal = np.zeros(len(SIGNAL_STATES))
    letter = _SIGNAL_ALIASES.get(obs.ego_signal, obs.ego_signal)
    if letter not in SIGNAL_STATES:
        raise SimError(f"unknown signal state {obs.ego_signal!r} (known: {SIGNAL_STATES})")
    signal[SIGNAL_STATES.index(letter)] = 1.0

    # the nearest agents, in the ego frame
    n_max, names = layout.n_agents, layout.agent_features
    agents = np.zeros((n_max, len(names)))
    mask = np.zeros(n_max)
    others = np.flatnonzero(np.arange(obs.num_agents) != e)
    d = np.hypot(obs.xy[others, 0] - ex, obs.xy[others, 1] - ey)
    rows = others[np.argsort(d, kind="stable")[:n_max]]
    n = rows.size
    if n:
        c, s = math.cos(eh), math.sin(eh)
        dx, dy = obs.xy[rows, 0] - ex, obs.xy[rows, 1] - ey
        dh = obs.heading[rows] - eh
        vx = obs.speed[rows] * np.cos(obs.heading[rows]) - ev * c
        vy = obs.speed[rows] * np.sin(obs.heading[rows]) - ev * s
        agents[:n, 0] = c * dx + s * dy
        agents[:n, 1] = -s * dx + c * dy
        agents[:n, 2], agents[:n, 3] = np.cos(dh), np.sin(dh)
        agents[:n, 4] = c * vx + s * vy
        agents[:n, 5] = -s * vx + c * vy
        agents[:n, 6:8] = obs.size[rows]
        k0 = len(AGENT_BASE)
        agents[np.arange(n), k0 + obs.kind[rows]] = 1.0
        mask[:n] = 1.0
        _fill_predictions(agents[:n], obs.ids[rows], view, layout)

    lo, hi = space_lo_hi
    return {
        "ego": np.clip(ego, lo["ego"], hi["ego"]).astype(np.float32),
        "signal": signal.astype(np.float32),
        "agents": np.clip(agents, lo["agents"], hi["agents"]).astype(np.float32),
        "agent_mask": mask.astype(np.float32),
    }


def _fill_predictions(
    out: np.ndarray, ids: np.ndarray, view: StepView, layout: ObservationLayout
) -> None:
    """Write the maneuver probabilities, flags and scores of agents ``ids`` into ``out``."""
    pred, scores = view.prediction, view.scores
    if pred is None or pred.num_agents == 0:
        return
    if not pred.has_maneuvers:
        raise SimError(
            f"the observation needs maneuver probabilities; predictor {pred.source!r} has "
            f"modes {pred.mode_names}"
        )
    order = pred.ids.argsort()
    pos = np.minimum(pred.ids[order].searchsorted(ids), order.size - 1)
    hit = pred.ids[order[pos]] == ids  # (n,) the agent was predicted
    j = order[pos[hit]]  # its column in the prediction
    base = len(AGENT_BASE) + len(KINDS)
    valid = pred.valid[j]
    probs = pred.probs[:, j].mean(axis=0)  # (h, Z) ensemble mean
    out[hit, base : base + len(MANEUVERS)] = np.where(valid[:, None], probs, 0.0)
    out[hit, base + len(MANEUVERS)] = valid
    if view.relevant is not None:
        out[hit, base + len(MANEUVERS) + 1] = view.relevant[j]
    if scores is None:
        return
    col = base + len(MANEUVERS) + 2
    for i, name in enumerate(layout.score_names):
        if name not in scores:
            raise SimError(f"score {name!r} was not computed this step (have: {scores.names})")
        out[hit, col + i] = np.asarray(scores[name])[j]


_BOUNDS: dict[ObservationLayout, tuple[dict, dict]] = {}


def _bounds_cache(layout: ObservationLayout) -> tuple[dict, dict]:
    """Per layout, the lower and upper bounds of ``ego`` and ``agents`` (float64)."""
    if layout not in _BOUNDS:
        space = layout.space()
        lo = {k: space[k].low.astype(np.float64) for k in ("ego", "agents")}
        hi = {k: space[k].high.astype(np.float64) for k in ("ego", "agents")}
        _BOUNDS[layout] = (lo, hi)
    return _BOUNDS[layout]
