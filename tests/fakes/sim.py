"""Small real stand-ins for the simulator tests: a straight road, hand-built scenes, a
constant-velocity prediction and predictor, and a short preset episode."""

from __future__ import annotations

import numpy as np

from predictors.base import TF, Prediction, Z
from sim.types import ConflictZone, RoadMap, Snapshot


def straight_map(stop_s: float = np.inf, zones: tuple[ConflictZone, ...] = ()) -> RoadMap:
    route = np.stack([np.linspace(0.0, 200.0, 41), np.zeros(41)], axis=1)
    return RoadMap(
        lanes=(route,),
        lane_ids=("r0",),
        crossings=(),
        stop_lines=np.zeros((0, 2, 2)),
        ego_route=route,
        ego_stop_s_m=stop_s,
        conflict_zones=zones,
        junction_center=np.array([110.0, 0.0]),
        radius_m=70.0,
        speed_limit_mps=13.89,
    )


def scene(
    t_s: float,
    ego_x: float,
    ego_v: float,
    others: list[tuple[float, float, float, float]] = (),
    signal: str = "",
    red_in_s: float = np.inf,
) -> Snapshot:
    """Ego (id 0) at ``(ego_x, 0)`` heading +x; ``others``: ``(x, y, heading, speed)``;
    ``signal`` the ego's signal letter, ``red_in_s`` its SPaT (seconds until it shows red)."""
    rows = [(ego_x, 0.0, 0.0, ego_v), *others]
    n = len(rows)
    arr = np.array(rows, dtype=np.float64)
    return Snapshot(
        t_s=t_s,
        ids=np.arange(n, dtype=np.int64),
        kind=np.zeros(n, dtype=np.int64),
        xy=arr[:, :2].copy(),
        heading=arr[:, 2].copy(),
        speed=arr[:, 3].copy(),
        accel=np.zeros(n),
        size=np.tile([4.5, 1.8], (n, 1)),
        ego=0,
        route_maneuver=np.zeros(n, dtype=np.int64),
        ego_signal=signal,
        ego_signal_red_in_s=red_in_s,
    )


def cv_prediction(snap: Snapshot, members: int = 2, maneuver: int = 0) -> Prediction:
    """A prediction of every non-ego agent: constant velocity under every maneuver."""
    rows = np.flatnonzero(np.arange(snap.num_agents) != snap.ego)
    n = rows.size
    t = np.arange(1, TF + 1) * 0.5
    vel = (
        np.stack([np.cos(snap.heading[rows]), np.sin(snap.heading[rows])], -1)
        * snap.speed[rows, None]
    )
    fut = snap.xy[rows, None, :] + vel[:, None, :] * t[None, :, None]  # (N, TF, 2)
    traj = np.broadcast_to(fut[None, :, None], (members, n, Z, TF, 2)).copy()
    probs = np.full((members, n, Z), 0.02)
    probs[..., maneuver] = 1.0 - 0.02 * (Z - 1)
    return Prediction(
        probs=probs, traj=traj, valid=np.ones(n, dtype=bool), ids=snap.ids[rows].copy(), source="cv"
    )


class ConstantVelocityPredictor:
    """A small real predictor for loop tests: constant velocity under every maneuver, with
    maneuver probabilities from the observed yaw rate and speed (K members, member k's
    speed scaled by ``1 + 0.05 k`` so the ensemble has a spread)."""

    name = "cv-test"

    def __init__(self, members: int = 3) -> None:
        self.members = members

    def predict(self, inp):
        from predictors.base import FRAME_DT_S

        n = inp.num_agents
        xy, yaw, v = inp.hist[:, -1, :2], inp.hist[:, -1, 2], inp.hist[:, -1, 3]
        prev = inp.valid[:, -2]
        dyaw = np.where(prev, np.angle(np.exp(1j * (yaw - inp.hist[:, -2, 2]))), 0.0)
        t = np.arange(1, TF + 1) * FRAME_DT_S
        unit = np.stack([np.cos(yaw), np.sin(yaw)], -1)
        scale = 1.0 + 0.05 * np.arange(self.members)
        traj = xy[None, :, None, None] + (
            scale[:, None, None, None, None]
            * v[None, :, None, None, None]
            * t[None, None, None, :, None]
            * unit[None, :, None, None, :]
        )
        traj = np.broadcast_to(traj, (self.members, n, Z, TF, 2)).astype(np.float64)
        logits = np.stack([np.ones(n), 4 * dyaw, -4 * dyaw, 2.0 - v], -1)
        p = np.exp(logits - logits.max(-1, keepdims=True))
        p = p / p.sum(-1, keepdims=True)
        probs = np.broadcast_to(p[None], (self.members, n, Z)).copy()
        return Prediction(
            probs=probs,
            traj=traj.copy(),
            valid=np.ones(n, bool),
            ids=inp.ids.copy(),
            source=self.name,
        )


def short(level: float = 0.0, duration_s: float = 6.0):
    """The ``sumo_cross`` preset at ``level`` with a 10 s warm-up and a short episode."""
    from scenarios.loader import load_scenario

    sc = load_scenario("sumo_cross", shift_level=level)
    episode = sc.episode.model_copy(update={"warmup_s": 10.0, "duration_s": duration_s})
    return sc.model_copy(update={"episode": episode})
