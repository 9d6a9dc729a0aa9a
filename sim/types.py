"""The state types every part of the simulator speaks: one world step and the static road.

World frame, metres, radians (heading 0 along +x, counter-clockwise), seconds. Kinds index
:data:`predictors.base.KINDS`; maneuvers index :data:`predictors.base.MANEUVERS`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np

from predictors.base import KINDS, MANEUVERS


@dataclass(frozen=True)
class Collision:
    """One collision reported by the world this step.

    Attributes:
        collider: id of the agent that caused it (SUMO's "collider"), or the first party.
        victim: id of the other party.
        kind: ``"vehicle"``, ``"pedestrian"`` or ``"junction"`` (SUMO's collision type).
        collider_kind, victim_kind: road-user kinds (strings of ``KINDS``).
    """

    collider: int
    victim: int
    kind: str
    collider_kind: str
    victim_kind: str

    def involves(self, agent_id: int) -> bool:
        return agent_id in (self.collider, self.victim)


@dataclass(frozen=True)
class Snapshot:
    """All agents of the world at one instant (ground truth or observed).

    Attributes:
        t_s: simulation time in seconds.
        ids: ``(N,)`` int64 agent ids, stable within an episode.
        kind: ``(N,)`` int64 index into ``KINDS``.
        xy: ``(N, 2)`` float64 centre of the footprint, metres.
        heading: ``(N,)`` float64 radians.
        speed: ``(N,)`` float64 m/s (>= 0).
        accel: ``(N,)`` float64 longitudinal acceleration, m/s^2.
        size: ``(N, 2)`` float64 length and width of the footprint, metres.
        ego: row index of the ego vehicle in the arrays, or -1 when absent.
        route_maneuver: ``(N,)`` int64 the maneuver each agent's route makes at the junction
            (index into ``MANEUVERS``), -1 when unknown (ground truth only; observed snapshots
            keep it for oracles and labels, never for predictors).
        collisions: collisions reported during the step that ended at ``t_s``.
        ego_signal: signal state ahead of the ego on its lane (SUMO letters: ``G``, ``g``,
            ``y``, ``r``, ``u``, ``o``; ``""`` when there is none).
        ego_signal_red_in_s: seconds until that signal stops the ego (shows red or
            red-yellow): the rest of its green and amber, as a connected vehicle learns it
            from the signal's SPaT message; 0 while it shows red, ``inf`` without a signal
            ahead or a backend that does not know (the planners then ignore it).
        signal_xy: ``(M, 2)`` position of each signal head (end of the controlled lane).
        signal_state: ``(M,)`` str state letter of each signal head.
        lane_of: agent id -> ``(lane id, front-bumper position along that lane in m)`` for
            the vehicles whose lane the backend knows (SUMO: every vehicle, ground truth; keyed
            by id so row filtering cannot misalign it); ``None`` when the backend has no lanes.
            For metrics only (:mod:`sim.metrics.ssm`), never for predictors.
    """

    t_s: float
    ids: np.ndarray
    kind: np.ndarray
    xy: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    size: np.ndarray
    ego: int = -1
    route_maneuver: np.ndarray | None = None
    collisions: tuple[Collision, ...] = ()
    ego_signal: str = ""
    ego_signal_red_in_s: float = math.inf
    signal_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    signal_state: np.ndarray = field(default_factory=lambda: np.zeros((0,), dtype="<U1"))
    lane_of: Mapping[int, tuple[str, float]] | None = None

    @property
    def num_agents(self) -> int:
        return int(self.ids.shape[0])

    @property
    def has_ego(self) -> bool:
        return self.ego >= 0

    @property
    def ego_id(self) -> int:
        return int(self.ids[self.ego]) if self.ego >= 0 else -1

    def index_of(self, agent_id: int) -> int:
        """Row of ``agent_id``, or -1."""
        hit = np.flatnonzero(self.ids == agent_id)
        return int(hit[0]) if hit.size else -1

    def kind_name(self, row: int) -> str:
        return KINDS[int(self.kind[row])]

    def validate(self) -> None:
        """Raise ``ValueError`` if shapes are inconsistent (for tests)."""
        n = self.ids.shape[0]
        for name, shape in {
            "kind": (n,),
            "xy": (n, 2),
            "heading": (n,),
            "speed": (n,),
            "accel": (n,),
            "size": (n, 2),
        }.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"{name} must be {shape}, got {getattr(self, name).shape}")
        if self.route_maneuver is not None and self.route_maneuver.shape != (n,):
            raise ValueError("route_maneuver must be (N,)")
        if not -1 <= self.ego < max(n, 0) + (0 if n else 1):
            raise ValueError(f"ego row {self.ego} out of range for {n} agents")
        if self.signal_xy.shape[0] != self.signal_state.shape[0]:
            raise ValueError("signal_xy and signal_state must have the same length")


@dataclass(frozen=True)
class ConflictZone:
    """Where the ego route crosses another movement's path.

    Attributes:
        center: ``(2,)`` metres.
        radius_m: radius of the zone, metres.
        ego_s_m: arc length along the ego route at the zone centre, metres.
        movement: short name of the crossing movement (e.g. ``"N->S"``, ``"crossing c0"``).
    """

    center: np.ndarray
    radius_m: float
    ego_s_m: float
    movement: str = ""


@dataclass(frozen=True)
class RoadMap:
    """The static road of one episode.

    Attributes:
        lanes: lane centre lines, each ``(P, 2)`` metres (approaches and internal lanes).
        lane_ids: the backend's id of each lane, aligned with ``lanes``.
        crossings: pedestrian crossings, each a ``(P, 2)`` centre line.
        stop_lines: ``(S, 2, 2)`` segments where vehicles stop on red.
        ego_route: ``(P, 2)`` the ego's path through the junction (empty when no ego).
        ego_stop_s_m: arc length of the ego's stop line along ``ego_route``, metres
            (``inf`` when the ego's approach has no stop line).
        conflict_zones: where the ego route meets other movements.
        junction_center: ``(2,)`` metres.
        radius_m: radius of interest around the junction, metres.
        speed_limit_mps: speed limit on the ego route, m/s.
        lane_widths: width of each lane of ``lanes``, metres (empty when unknown).
        lane_paths: every lane-level way through the junction as lane ids (incoming lane,
            internal lane(s), outgoing lane), for SUMO-style conflict geometry (empty when the
            backend has no lane graph).
        lane_path_maneuvers: maneuver index (into ``MANEUVERS``) of each of ``lane_paths``.
    """

    lanes: tuple[np.ndarray, ...]
    lane_ids: tuple[str, ...]
    crossings: tuple[np.ndarray, ...]
    stop_lines: np.ndarray
    ego_route: np.ndarray
    ego_stop_s_m: float
    conflict_zones: tuple[ConflictZone, ...]
    junction_center: np.ndarray
    radius_m: float
    speed_limit_mps: float
    lane_widths: tuple[float, ...] = ()
    lane_paths: tuple[tuple[str, ...], ...] = ()
    lane_path_maneuvers: tuple[int, ...] = ()


@dataclass(frozen=True)
class GateDecision:
    """What the gate decided this step, and why.

    Attributes:
        fallback: True when the conservative plan is in charge.
        score_name: the score the gate watches (``""`` for policies that watch none).
        value: the triggering (or largest relevant) score value; ``nan`` when none.
        threshold: the calibrated threshold of ``score_name``; ``nan`` when none.
        agent_id: the agent behind ``value``, -1 when none.
        reason: ``"nominal"``, ``"alarm"``, ``"hold"`` (hysteresis), ``"fault"``,
            ``"random"``, ``"oracle"`` or ``"always"``.
    """

    fallback: bool
    score_name: str = ""
    value: float = float("nan")
    threshold: float = float("nan")
    agent_id: int = -1
    reason: str = "nominal"


class DecisionLog:
    """The episode's one record of decisions: ``(t_s, GateDecision)`` per step with an ego,
    in step order. The loop appends to it; the metrics and the recorder read it.

    ``t_s`` is the ground-truth time of the step (with sensing latency the policy decided on
    an older observation).
    """

    def __init__(self) -> None:
        self._times: list[float] = []
        self._decisions: list[GateDecision] = []

    def append(self, t_s: float, decision: GateDecision) -> None:
        """Add the decision of the step at ``t_s`` (seconds, not before the last one).

        Raises:
            ValueError: a time before the last entry's (the log is in step order).
        """
        if self._times and t_s < self._times[-1]:
            raise ValueError(f"decision at {t_s} s after one at {self._times[-1]} s")
        self._times.append(float(t_s))
        self._decisions.append(decision)

    def __len__(self) -> int:
        return len(self._decisions)

    def __iter__(self) -> Iterator[tuple[float, GateDecision]]:
        return zip(self._times, self._decisions, strict=True)

    @property
    def latest(self) -> GateDecision | None:
        """The last decision, ``None`` while the log is empty."""
        return self._decisions[-1] if self._decisions else None

    def fallback(self) -> np.ndarray:
        """``(M,)`` bool: the fallback flag of every entry."""
        return np.array([d.fallback for d in self._decisions], dtype=bool)

    def reasons(self) -> list[str]:
        """The reason of every entry."""
        return [d.reason for d in self._decisions]


MANEUVER_INDEX: dict[str, int] = {m: i for i, m in enumerate(MANEUVERS)}
KIND_INDEX: dict[str, int] = {k: i for i, k in enumerate(KINDS)}
