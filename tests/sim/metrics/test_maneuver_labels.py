"""Tests of the offline maneuver labeler on constructed tracks, per road-user kind."""

from __future__ import annotations

import numpy as np
import pytest

from predictors.base import KINDS, MANEUVERS, TF
from sim.metrics.maneuver_labels import LabelThresholds, heading_change, label_maneuvers

DT = 0.5


def arc_track(speed: float, yaw_rate: float, heading0: float = 0.3):
    """A constant-speed, constant-yaw-rate future from the origin: (xy (TF,2), heading, speed)."""
    t = DT * np.arange(1, TF + 1)
    heading = heading0 + yaw_rate * t
    fine = np.linspace(0.0, t[-1], 601)
    h = heading0 + yaw_rate * fine
    x = np.concatenate([[0.0], np.cumsum(np.cos(h[1:]) * speed * np.diff(fine))])
    y = np.concatenate([[0.0], np.cumsum(np.sin(h[1:]) * speed * np.diff(fine))])
    idx = np.searchsorted(fine, t)
    return np.stack([x[idx], y[idx]], axis=1), heading, np.full(TF, speed), heading0


CASES = {  # kind: (cruise speed m/s, turn through 90 degrees over the horizon)
    "car": 9.0,
    "truck": 7.0,
    "bus": 7.0,
    "motorcycle": 10.0,
    "bicycle": 4.0,
    "pedestrian": 1.3,
}


@pytest.mark.parametrize("kind_name", KINDS)
def test_constructed_tracks_per_kind(kind_name: str) -> None:
    v = CASES[kind_name]
    yaw_90 = np.radians(90.0) / (DT * TF)
    tracks = {
        "straight": arc_track(v, np.radians(2.0)),
        "left": arc_track(v, yaw_90),
        "right": arc_track(v, -yaw_90),
        "stop": arc_track(0.1 * v * 0.5, 0.0),
    }
    names = list(tracks)
    xy = np.stack([tracks[n][0] for n in names])
    heading = np.stack([tracks[n][1] for n in names])
    speed = np.stack([tracks[n][2] for n in names])
    h0 = np.array([tracks[n][3] for n in names])
    kind = np.full(len(names), KINDS.index(kind_name))
    labels = label_maneuvers(
        h0, xy, heading, speed, kind, np.ones((4, TF), bool), xy_now=np.zeros((4, 2))
    )
    assert [MANEUVERS[i] for i in labels] == names


def test_thresholds_are_kind_specific() -> None:
    # a slow pedestrian walk is a move for a pedestrian but a stop for a car
    xy, heading, speed, h0 = arc_track(0.8, 0.0)
    kinds = np.array([KINDS.index("pedestrian"), KINDS.index("car")])
    labels = label_maneuvers(
        np.full(2, h0),
        np.stack([xy, xy]),
        np.stack([heading, heading]),
        np.stack([speed, speed]),
        kinds,
        np.ones((2, TF), bool),
    )
    assert [MANEUVERS[i] for i in labels] == ["straight", "stop"]
    # a 40-degree bend is a turn for a car and lane-keeping for a pedestrian
    xy, heading, speed, h0 = arc_track(5.0, np.radians(40.0) / 3.0)
    labels = label_maneuvers(
        np.full(2, h0),
        np.stack([xy, xy]),
        np.stack([heading, heading]),
        np.stack([speed, speed]),
        kinds,
        np.ones((2, TF), bool),
    )
    assert [MANEUVERS[i] for i in labels] == ["straight", "left"]


def test_incomplete_future_is_unknown_and_wrapping() -> None:
    xy, heading, speed, h0 = arc_track(8.0, np.radians(170.0) / 3.0, heading0=3.0)
    valid = np.ones((2, TF), bool)
    valid[1, -1] = False
    labels = label_maneuvers(
        np.full(2, h0),
        np.stack([xy, xy]),
        np.stack([heading, heading]),
        np.stack([speed, speed]),
        np.zeros(2, int),
        valid,
    )
    assert labels.tolist() == [MANEUVERS.index("left"), -1]  # crosses +-pi, still a left
    assert heading_change(np.array([3.0]), np.array([[-3.0] * TF]))[0] == pytest.approx(
        2 * np.pi - 6.0
    )


def test_custom_thresholds_validated() -> None:
    with pytest.raises(ValueError):
        LabelThresholds(stop_speed_mps=(1.0, 2.0))
    t = LabelThresholds(turn_angle_rad=(np.radians(100.0),) * len(KINDS))
    xy, heading, speed, h0 = arc_track(9.0, np.radians(90.0) / 3.0)
    lab = label_maneuvers(
        np.array([h0]),
        xy[None],
        heading[None],
        speed[None],
        np.zeros(1, int),
        np.ones((1, TF), bool),
        thresholds=t,
    )
    assert MANEUVERS[lab[0]] == "straight"
    assert set(t.as_dict()["turn_angle_rad"]) == set(KINDS)


def test_labels_agree_with_sumo_routes() -> None:
    """Labeler vs SUMO's route maneuver on vehicles whose junction crossing lies inside the
    3 s horizon (stop labels excluded): the issue asks for >= 95%."""
    from scenarios.loader import load_scenario
    from sim.experiments.collect_episode import collect_windows
    from sim.worlds.sumo.world import SumoWorld

    base = load_scenario("sumo_cross")
    scenario = base.model_copy(
        update={
            "episode": base.episode.model_copy(update={"warmup_s": 40.0, "duration_s": 90.0}),
            "ego": base.ego.model_copy(update={"enabled": False}),
        }
    )
    agree = total = 0
    with SumoWorld(scenario) as world:
        for seed in (11, 12):
            _, stats = collect_windows(world, episode=0, seed=seed, stride_s=0.5)
            agree += stats["agree"]
            total += stats["agree_total"]
    print(f"labeler vs SUMO route agreement: {agree}/{total} = {agree / max(total, 1):.3f}")
    assert total >= 30
    assert agree / total >= 0.95
