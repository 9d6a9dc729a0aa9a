"""The offline maneuver labeler (paper, section IV-A-2): straight, left, right or stop.

Each agent's ground-truth future over the 3 s horizon (``TF = 6`` frames at 2 Hz) gets one
label from its speed, displacement and heading change, with thresholds per road-user kind
(:class:`LabelThresholds`):

1. **stop** if the mean future speed is below ``stop_speed_mps[kind]`` or the distance
   travelled over the horizon is below ``stop_dist_m[kind]``;
2. else **left** if the signed heading change over the horizon exceeds
   ``turn_angle_rad[kind]`` (counter-clockwise positive), **right** if it is below minus that;
3. else **straight**.

The heading change is accumulated frame by frame (each step wrapped to ``[-pi, pi)``), so a
U-turn counts as about ``+-pi`` rather than wrapping around. A label is ``-1`` (unknown)
unless every future frame is valid.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from predictors.base import KINDS, MANEUVERS, NUM_KINDS

STRAIGHT, LEFT, RIGHT, STOP = (MANEUVERS.index(m) for m in ("straight", "left", "right", "stop"))


def _per_kind(values: dict[str, float]) -> tuple[float, ...]:
    return tuple(float(values[k]) for k in KINDS)


@dataclass(frozen=True)
class LabelThresholds:
    """Kind-specific thresholds of the labeler, each a tuple aligned with ``KINDS``.

    Attributes:
        stop_speed_mps: mean future speed below which the agent "stops", m/s.
        stop_dist_m: distance travelled over the horizon below which it "stops", metres.
        turn_angle_rad: |signed heading change| over the horizon above which it turns, rad.

    Defaults: vehicles turn through a junction by ~90 degrees, so 30 degrees separates a
    turn from lane keeping and lane changes (< 15 degrees) with margin; bicycles and
    pedestrians weave more, so they need larger angles, and they move slower, so their stop
    thresholds are lower.
    """

    stop_speed_mps: tuple[float, ...] = field(
        default=_per_kind(
            {"car": 1.0, "truck": 1.0, "bus": 1.0, "motorcycle": 1.0}
            | {"bicycle": 0.6, "pedestrian": 0.3}
        )
    )
    stop_dist_m: tuple[float, ...] = field(
        default=_per_kind(
            {"car": 2.0, "truck": 2.0, "bus": 2.0, "motorcycle": 2.0}
            | {"bicycle": 1.2, "pedestrian": 0.6}
        )
    )
    turn_angle_rad: tuple[float, ...] = field(
        default=_per_kind(
            {
                "car": np.radians(30.0),
                "truck": np.radians(30.0),
                "bus": np.radians(30.0),
                "motorcycle": np.radians(30.0),
                "bicycle": np.radians(35.0),
                "pedestrian": np.radians(45.0),
            }
        )
    )

    def __post_init__(self) -> None:
        for name in ("stop_speed_mps", "stop_dist_m", "turn_angle_rad"):
            values = getattr(self, name)
            if len(values) != NUM_KINDS or min(values) < 0:
                raise ValueError(f"{name} needs {NUM_KINDS} non-negative values (one per kind)")

    def as_dict(self) -> dict[str, dict[str, float]]:
        """JSON-able form, keyed by kind name (for manifests)."""
        return {
            name: dict(zip(KINDS, getattr(self, name), strict=True))
            for name in ("stop_speed_mps", "stop_dist_m", "turn_angle_rad")
        }


DEFAULT_THRESHOLDS = LabelThresholds()


def heading_change(heading_now: np.ndarray, future_heading: np.ndarray) -> np.ndarray:
    """Signed heading change over the horizon, accumulated per frame, radians.

    Args:
        heading_now: ``(N,)`` radians.
        future_heading: ``(N, TF)`` radians.

    Returns:
        ``(N,)`` counter-clockwise positive.
    """
    seq = np.concatenate([heading_now[:, None], future_heading], axis=1)
    steps = (np.diff(seq, axis=1) + np.pi) % (2.0 * np.pi) - np.pi
    return steps.sum(axis=1)


def label_maneuvers(
    heading_now: np.ndarray,
    future_xy: np.ndarray,
    future_heading: np.ndarray,
    future_speed: np.ndarray,
    kind: np.ndarray,
    valid: np.ndarray,
    xy_now: np.ndarray | None = None,
    thresholds: LabelThresholds = DEFAULT_THRESHOLDS,
) -> np.ndarray:
    """Label every agent's future with a maneuver index (vectorised over agents).

    Args:
        heading_now: ``(N,)`` current heading, radians.
        future_xy: ``(N, TF, 2)`` future positions at 0.5 s ... 3 s, metres.
        future_heading: ``(N, TF)`` radians.
        future_speed: ``(N, TF)`` m/s.
        kind: ``(N,)`` index into ``KINDS``.
        valid: ``(N, TF)`` bool future frame exists (or ``(N,)`` for the whole horizon).
        xy_now: optional ``(N, 2)`` current position; the travelled distance then includes
            the first 0.5 s (otherwise it spans frames 1 ... TF only).
        thresholds: the kind-specific thresholds.

    Returns:
        ``(N,)`` int64 index into ``MANEUVERS``; ``-1`` where the future is incomplete.
    """
    kind = np.asarray(kind, dtype=np.int64)
    valid = np.asarray(valid, dtype=bool)
    full = valid if valid.ndim == 1 else valid.all(axis=1)
    path = future_xy if xy_now is None else np.concatenate([xy_now[:, None], future_xy], axis=1)
    dist = np.linalg.norm(np.diff(path, axis=1), axis=2).sum(axis=1)
    mean_speed = future_speed.mean(axis=1)
    turn = heading_change(heading_now, future_heading)

    stop_v = np.asarray(thresholds.stop_speed_mps)[kind]
    stop_d = np.asarray(thresholds.stop_dist_m)[kind]
    angle = np.asarray(thresholds.turn_angle_rad)[kind]
    label = np.full(kind.shape, STRAIGHT, dtype=np.int64)
    label[turn > angle] = LEFT
    label[turn < -angle] = RIGHT
    label[(mean_speed < stop_v) | (dist < stop_d)] = STOP
    label[~full] = -1
    return label
