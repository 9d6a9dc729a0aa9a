"""A multi-object tracker: what the ego's perception makes of anonymous detections.

The sensing model (:mod:`sim.perception.sensing`) reports noisy detections of the agents it
sees; the tracker turns them into tracks with stable ids and smoothed states, which the
predictor and the planners see instead of the raw detections. Metrics stay on ground truth.

Per step (``dt_s``), for every agent kind separately (a car is never associated with a
pedestrian):

1. **predict** every track with a constant-velocity Kalman filter, state ``[x, y, vx, vy]``
   (m, m/s), white-acceleration process noise of standard deviation ``accel_std_mps2`` (per
   kind: vehicles brake and turn harder than pedestrians walk);
2. **gate**: a detection may update a track only when the squared Mahalanobis distance of its
   measured position and velocity to the track's prediction is within the ``gate_prob``
   quantile of the chi-square distribution with 4 degrees of freedom (the velocity term keeps
   crossing agents apart where their positions coincide);
3. **associate** gated pairs by minimum total squared distance
   (:func:`scipy.optimize.linear_sum_assignment`);
4. **update** each associated track with the detection's position and velocity (speed along
   its heading); the velocity measurement's noise grows with speed times the heading noise;
5. **birth and death**: an unassociated detection starts a *tentative* track, confirmed after
   ``birth_hits`` hits (tentative tracks that miss once are dropped); a confirmed track is
   dropped after more than ``max_misses_s`` without a hit, and reported while it has missed for
   at most ``coast_s`` (at its predicted state).

Detections are anonymous to the tracker: it never reads their world ids for association. Each
track remembers the world id of the detection it was last updated with (:attr:`Tracks.truth_ids`);
only evaluation reads it (tracking metrics, the online failure detection, the oracle policy).

The ego's own state comes from localisation, not from perception: it passes through unchanged,
with its world id, as row 0 of the output.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from predictors.base import KINDS
from scenarios.spec import Sensing
from sim.types import Snapshot

TRACK_ID_BASE = 1_000_000
"""Track ids start here, so that they never collide with a world id (the ego keeps its own)."""

_PEDESTRIAN = KINDS.index("pedestrian")
_BICYCLE = KINDS.index("bicycle")


@dataclass(frozen=True)
class TrackerConfig:
    """The tracker's tuning: the sensor it was built for and the motion it expects.

    The defaults match the in-distribution sensor of the presets (0.1 m position and 0.01 rad
    heading noise); :meth:`for_sensing` matches the noise levels to a scenario's sensor (the
    stack knows its sensor's specification), so that a sensing shift acts through noisier,
    sparser detections rather than through a mis-tuned filter that loses every track.

    Attributes:
        pos_std_m: position noise of a detection, metres.
        heading_std_rad: heading noise of a detection, radians.
        speed_std_mps: noise of a detection's speed, m/s (floor of the velocity noise).
        accel_std_mps2: process noise of vehicles, m/s^2 (white acceleration).
        vru_accel_std_mps2: process noise of pedestrians and bicycles, m/s^2.
        gate_prob: chi-square (4 dof) quantile of the gate.
        birth_hits: hits that confirm a tentative track.
        max_misses_s: a confirmed track without a hit for longer than this is dropped, seconds.
        coast_s: a confirmed track is reported while it has missed for at most this long, s.
        min_moving_speed_mps: below this speed a track's heading is not the velocity's
            direction (noise for a standing agent) but its detected headings averaged ...
        heading_gain: ... exponentially, with this weight per step on the newest detection.
    """

    pos_std_m: float = 0.1
    heading_std_rad: float = 0.01
    speed_std_mps: float = 0.3
    accel_std_mps2: float = 3.0
    vru_accel_std_mps2: float = 1.5
    gate_prob: float = 0.999
    birth_hits: int = 2
    max_misses_s: float = 1.5
    coast_s: float = 0.5
    min_moving_speed_mps: float = 0.5
    heading_gain: float = 0.1

    @classmethod
    def for_sensing(cls, sensing: Sensing) -> TrackerConfig:
        """The default tuning with the noise levels of ``sensing`` (floored at the defaults)."""
        base = cls()
        return cls(
            pos_std_m=max(base.pos_std_m, sensing.pos_noise_std_m),
            heading_std_rad=max(base.heading_std_rad, sensing.heading_noise_std_rad),
        )

    def __post_init__(self) -> None:
        if min(self.pos_std_m, self.speed_std_mps, self.accel_std_mps2) <= 0:
            raise ValueError("tracker noise levels must be > 0")
        if not 0.0 < self.gate_prob < 1.0:
            raise ValueError(f"gate_prob must be in (0, 1), got {self.gate_prob}")
        if not 0.0 < self.heading_gain <= 1.0:
            raise ValueError(f"heading_gain must be in (0, 1], got {self.heading_gain}")
        if self.birth_hits < 1:
            raise ValueError(f"birth_hits must be >= 1, got {self.birth_hits}")


@dataclass(frozen=True)
class Tracks:
    """One step's tracks.

    Attributes:
        snapshot: the tracked scene as a :class:`~sim.types.Snapshot`: the ego (row 0, its
            world id, when present) and every reported track (``ids`` are track ids, at least
            :data:`TRACK_ID_BASE`), with filtered ``xy``, ``speed`` and ``heading``; ``kind``,
            ``size`` and ``accel`` from the last associated detection (``accel`` 0 while
            coasting); signals as detected.
        truth_ids: ``(N,)`` int64 world id of the detection each row was last updated with
            (the ego's own id for the ego). For evaluation only.
        coasting: ``(N,)`` bool, True for tracks reported at their predicted state this step.
    """

    snapshot: Snapshot
    truth_ids: np.ndarray
    coasting: np.ndarray


class Tracker:
    """Constant-velocity Kalman tracks of every non-ego detection (see the module docstring).

    Args:
        dt_s: the step between two calls of :meth:`update`, seconds.
        config: the tuning.
    """

    def __init__(self, dt_s: float, config: TrackerConfig | None = None) -> None:
        if dt_s <= 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        self.dt_s = float(dt_s)
        self.config = config or TrackerConfig()
        c = self.config
        self._gate = float(chi2.ppf(c.gate_prob, df=4))
        self._max_misses = max(1, round(c.max_misses_s / self.dt_s))
        self._coast = round(c.coast_s / self.dt_s)
        dt = self.dt_s
        self._F = np.array([[1, 0, dt, 0], [0, 1, 0, dt], [0, 0, 1, 0], [0, 0, 0, 1]], float)
        g = np.array([[0.5 * dt * dt, 0], [0, 0.5 * dt * dt], [dt, 0], [0, dt]])
        self._Q_unit = g @ g.T  # times the acceleration variance
        self.reset()

    # ----------------------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget every track (new episode); track ids start again at TRACK_ID_BASE."""
        self._x = np.zeros((0, 4))  # (T, 4) state
        self._P = np.zeros((0, 4, 4))  # (T, 4, 4) covariance
        self._id = np.zeros(0, np.int64)
        self._kind = np.zeros(0, np.int64)
        self._size = np.zeros((0, 2))
        self._accel = np.zeros(0)
        self._heading = np.zeros(0)  # last detected heading, radians
        self._truth = np.zeros(0, np.int64)
        self._route = np.zeros(0, np.int64)
        self._hits = np.zeros(0, np.int64)
        self._misses = np.zeros(0, np.int64)
        self._confirmed = np.zeros(0, bool)
        self._next_id = TRACK_ID_BASE

    @property
    def num_tracks(self) -> int:
        """Tracks held, tentative and coasting ones included."""
        return int(self._id.size)

    # ------------------------------------------------------------------------------ step
    def update(self, observed: Snapshot) -> Tracks:
        """Advance every track by one step and update it with this step's detections.

        Args:
            observed: the sensing model's output for this step (its ids are ignored for
                association; they are kept as :attr:`Tracks.truth_ids`).
        """
        self._predict()
        det = np.arange(observed.num_agents)
        if observed.has_ego:
            det = det[det != observed.ego]
        z, r = self._measurements(observed, det)
        track_of_det, s_inv = self._associate(observed, det, z, r)
        hit = track_of_det >= 0
        rows = track_of_det[hit]
        self._kalman_update(rows, z[hit], s_inv)
        self._absorb(observed, det[hit], rows)
        self._misses += 1
        self._misses[rows] = 0
        self._hits[rows] += 1
        self._confirmed |= self._hits >= self.config.birth_hits
        # tentative tracks that missed once, and confirmed ones missed too long, are dropped
        keep = np.where(self._confirmed, self._misses <= self._max_misses, self._misses == 0)
        self._keep(keep)
        self._birth(observed, det[~hit], z[~hit], r[~hit])
        return self._report(observed)

    def _predict(self) -> None:
        if not self._id.size:
            return
        q = np.where(
            (self._kind == _PEDESTRIAN) | (self._kind == _BICYCLE),
            self.config.vru_accel_std_mps2,
            self.config.accel_std_mps2,
        )
        self._x = self._x @ self._F.T
        self._P = self._F @ self._P @ self._F.T + (q**2)[:, None, None] * self._Q_unit

    def _measurements(self, obs: Snapshot, det: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(D, 4)`` measured ``[x, y, vx, vy]`` and ``(D, 4)`` their noise variances."""
        c = self.config
        speed, heading = obs.speed[det], obs.heading[det]
        z = np.empty((det.size, 4))
        z[:, :2] = obs.xy[det]
        z[:, 2] = speed * np.cos(heading)
        z[:, 3] = speed * np.sin(heading)
        var_v = c.speed_std_mps**2 + (speed * c.heading_std_rad) ** 2
        r = np.empty((det.size, 4))
        r[:, :2] = c.pos_std_m**2
        r[:, 2:] = var_v[:, None]
        return z, r

    def _associate(
        self, obs: Snapshot, det: np.ndarray, z: np.ndarray, r: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(D,)`` the track row each detection updates, or -1, and ``(A, 4, 4)`` the
        inverse innovation covariance of each associated pair, in detection order (the
        Kalman update's, computed here once)."""
        out = np.full(det.size, -1, np.int64)
        none = np.zeros((0, 4, 4))
        if not det.size or not self._id.size:
            return out, none
        diff = z[:, None, :] - self._x[None]  # (D, T, 4)
        # Candidates: same kind, and the position part of the distance within the gate. The
        # squared Mahalanobis distance of a sub-vector (under its marginal covariance) never
        # exceeds the whole vector's, so a pair outside the position gate is outside the
        # gate; the 0.1 % margin covers rounding. The full 4x4 distance, the costly part
        # (one inverse per pair), is then computed for the candidates only (a few per
        # detection instead of every track).
        p = self._P[None, :, :2, :2]  # (1, T, 2, 2)
        a = p[..., 0, 0] + r[:, None, 0]
        c = p[..., 1, 1] + r[:, None, 1]
        b = 0.5 * (p[..., 0, 1] + p[..., 1, 0])
        dx, dy = diff[..., 0], diff[..., 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            pos_d2 = (c * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / (a * c - b * b)
        candidate = (obs.kind[det][:, None] == self._kind[None, :]) & ~(
            pos_d2 > self._gate * 1.001
        )  # NaN stays a candidate: the full distance decides
        d_c, t_c = np.nonzero(candidate)
        # squared Mahalanobis distance of each candidate detection to its track's prediction
        s_inv = np.linalg.inv(self._P[t_c] + r[d_c][:, :, None] * np.eye(4))  # (C, 4, 4)
        diff_c = diff[d_c, t_c]  # (C, 4)
        d2 = np.full(candidate.shape, np.inf)
        d2[d_c, t_c] = np.einsum("ci,cij,cj->c", diff_c, s_inv, diff_c)
        allowed = d2 <= self._gate
        if not allowed.any():
            return out, none
        cost = np.where(allowed, d2, self._gate * 1e3)
        d_idx, t_idx = linear_sum_assignment(cost)
        ok = allowed[d_idx, t_idx]
        out[d_idx[ok]] = t_idx[ok]
        pair = np.full(candidate.shape, -1, np.int64)  # candidate index of each (d, t)
        pair[d_c, t_c] = np.arange(d_c.size)
        hit = np.flatnonzero(out >= 0)  # d_idx is sorted: detection order
        return out, s_inv[pair[hit, out[hit]]]

    def _kalman_update(self, rows: np.ndarray, z: np.ndarray, s_inv: np.ndarray) -> None:
        """Update tracks ``rows`` with measurements ``z`` (A, 4); ``s_inv`` (A, 4, 4) the
        inverse innovation covariances (H is the identity: ``P + R``)."""
        if not rows.size:
            return
        p = self._P[rows]  # (A, 4, 4)
        gain = p @ s_inv
        self._x[rows] = self._x[rows] + np.einsum("aij,aj->ai", gain, z - self._x[rows])
        self._P[rows] = (np.eye(4) - gain) @ p

    def _absorb(self, obs: Snapshot, det: np.ndarray, rows: np.ndarray) -> None:
        """Carry the detections' attributes (kind, size, heading, world id) to their tracks."""
        self._size[rows] = obs.size[det]
        self._accel[rows] = obs.accel[det]
        # heading: the filtered velocity's direction while moving; standing, the detections
        # averaged (exponentially, ``heading_gain`` per step) from the heading it stopped with: a
        # standing vehicle does not turn, and its detected heading's noise (0.1 rad at sensing
        # level 1) tilts a 12 m bus's footprint 0.6 m into the next lane
        vx, vy = self._x[rows, 2], self._x[rows, 3]
        moving = np.hypot(vx, vy) >= self.config.min_moving_speed_mps
        old = self._heading[rows]
        step = np.angle(np.exp(1j * (obs.heading[det] - old)))
        standing = old + self.config.heading_gain * step
        self._heading[rows] = np.where(moving, np.arctan2(vy, vx), standing)
        self._truth[rows] = obs.ids[det]
        if obs.route_maneuver is not None:
            self._route[rows] = obs.route_maneuver[det]

    def _keep(self, keep: np.ndarray) -> None:
        for name in (
            "_x", "_P", "_id", "_kind", "_size", "_accel", "_heading", "_truth", "_route",
            "_hits", "_misses", "_confirmed",
        ):  # fmt: skip
            setattr(self, name, getattr(self, name)[keep])

    def _birth(self, obs: Snapshot, det: np.ndarray, z: np.ndarray, r: np.ndarray) -> None:
        n = det.size
        if not n:
            return
        p0 = np.zeros((n, 4, 4))
        p0[:, np.arange(4), np.arange(4)] = r
        route = obs.route_maneuver[det] if obs.route_maneuver is not None else np.full(n, -1)
        new = {
            "_x": z,
            "_P": p0,
            "_id": np.arange(self._next_id, self._next_id + n, dtype=np.int64),
            "_kind": obs.kind[det],
            "_size": obs.size[det],
            "_accel": obs.accel[det],
            "_heading": obs.heading[det],
            "_truth": obs.ids[det],
            "_route": route,
            "_hits": np.ones(n, np.int64),
            "_misses": np.zeros(n, np.int64),
            "_confirmed": np.full(n, self.config.birth_hits <= 1),
        }
        self._next_id += n
        for name, value in new.items():
            setattr(self, name, np.concatenate([getattr(self, name), value]))

    def _report(self, obs: Snapshot) -> Tracks:
        show = self._confirmed & (self._misses <= self._coast)
        x = self._x[show]
        speed = np.hypot(x[:, 2], x[:, 3])
        moving = speed >= self.config.min_moving_speed_mps
        heading = np.where(moving, np.arctan2(x[:, 3], x[:, 2]), self._heading[show])
        heading = np.angle(np.exp(1j * heading))  # in (-pi, pi]
        coasting = self._misses[show] > 0
        accel = np.where(coasting, 0.0, self._accel[show])
        ego_rows = [obs.ego] if obs.has_ego else []

        def stack(ego_part: np.ndarray, track_part: np.ndarray) -> np.ndarray:
            return np.concatenate([ego_part[ego_rows], track_part])

        snapshot = replace(
            obs,
            ids=stack(obs.ids, self._id[show]),
            kind=stack(obs.kind, self._kind[show]),
            xy=stack(obs.xy, x[:, :2]),
            heading=stack(obs.heading, heading),
            speed=stack(obs.speed, speed),
            accel=stack(obs.accel, accel),
            size=stack(obs.size, self._size[show]),
            ego=0 if obs.has_ego else -1,
            route_maneuver=None
            if obs.route_maneuver is None
            else stack(obs.route_maneuver, self._route[show]),
            lane_of=None,
        )
        return Tracks(
            snapshot=snapshot,
            truth_ids=stack(obs.ids, self._truth[show]),
            coasting=np.concatenate([np.zeros(len(ego_rows), bool), coasting]),
        )
