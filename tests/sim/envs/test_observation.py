"""The observation of a hand-built step: the ego frame, the nearest agents, predictions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from detectors.base import Scores
from predictors.base import KINDS, MANEUVERS
from sim.envs.observation import (
    EGO_FEATURES,
    NO_STOP_LINE_M,
    SIGNAL_STATES,
    ObservationLayout,
    RouteFrame,
    build_observation,
)
from sim.errors import SimError
from sim.geometry.route import JUNCTION_RADIUS_M
from sim.loop.step_view import StepView
from sim.planning.planner import PlanResult
from sim.types import GateDecision
from tests.fakes.sim import cv_prediction, scene, straight_map


def view_of(snap, pred=None, scores=None, relevant=None, fallback=False) -> StepView:
    plan = PlanResult(0.5, np.zeros(2), np.zeros(2), np.zeros((2, 2)), 0, "free")
    gate = GateDecision(fallback=fallback, reason="alarm" if fallback else "nominal")
    return StepView(snap.t_s, snap, snap, pred, scores, relevant, gate, plan, snap.ids)


def test_agents_in_the_ego_frame_nearest_first_with_their_predictions():
    # the ego at x = 50 heading +x at 8 m/s; a car 30 m ahead, a car 10 m to the left going
    # north, and one 100 m away (beyond n_agents = 2)
    snap = scene(
        0.0, 50.0, 8.0,
        [(80.0, 0.0, 0.0, 5.0), (50.0, 10.0, math.pi / 2, 4.0), (150.0, 0.0, 0.0, 1.0)],
        signal="r",
    )  # fmt: skip
    pred = cv_prediction(snap, members=2, maneuver=1)  # ids 1, 2, 3; "left" most likely
    te = np.array([0.1, 0.2, 0.3])
    scores = Scores(pred.ids, {"TE": te, "MI": 2 * te, "FPE_z": 3 * te})
    relevant = np.array([True, False, False])
    layout = ObservationLayout(n_agents=2)
    frame = RouteFrame(straight_map(stop_s=70.0))
    obs = build_observation(view_of(snap, pred, scores, relevant, True), frame, layout, 10.0)
    assert layout.space().contains(obs)

    ego = dict(zip(EGO_FEATURES, obs["ego"], strict=True))
    front = 50.0 + 2.25  # centre + half the 4.5 m length
    assert ego["speed_mps"] == pytest.approx(8.0)
    assert ego["stop_line_m"] == pytest.approx(70.0 - front)
    # no conflict zones: the junction ends JUNCTION_RADIUS_M past its centre at x = 110
    exit_s = 110.0 + JUNCTION_RADIUS_M
    assert ego["route_progress"] == pytest.approx(front / exit_s)
    assert ego["junction_exit_m"] == pytest.approx(exit_s - front, abs=1e-4)
    assert ego["gate_fallback"] == 1.0 and ego["target_speed_mps"] == 10.0
    assert obs["signal"][SIGNAL_STATES.index("r")] == 1.0 and obs["signal"].sum() == 1.0

    cols = {name: i for i, name in enumerate(layout.agent_features)}
    a = obs["agents"]
    np.testing.assert_array_equal(obs["agent_mask"], [1.0, 1.0])
    # row 0: the car on the left (10 m) is nearer than the one ahead (30 m)
    assert a[0, cols["x_m"]] == pytest.approx(0.0, abs=1e-5)
    assert a[0, cols["y_m"]] == pytest.approx(10.0)
    assert a[0, cols["sin_dh"]] == pytest.approx(1.0)
    # relative velocity in the ego frame: (0, 4) - (8, 0)
    assert a[0, cols["vx_mps"]] == pytest.approx(-8.0)
    assert a[0, cols["vy_mps"]] == pytest.approx(4.0)
    assert a[1, cols["x_m"]] == pytest.approx(30.0) and a[1, cols["vx_mps"]] == pytest.approx(-3.0)
    assert a[0, cols[f"kind_{KINDS[0]}"]] == 1.0
    assert a[:, [cols[f"kind_{k}"] for k in KINDS]].sum(axis=1).tolist() == [1.0, 1.0]
    probs = a[:, [cols[f"p_{m}"] for m in MANEUVERS]]
    np.testing.assert_allclose(probs, pred.probs.mean(0)[[1, 0]], atol=1e-6)
    assert probs[:, 1].min() > 0.9
    # the scores and flags of the agent behind each row (ids 2 then 1)
    np.testing.assert_allclose(a[:, cols["score_TE"]], [0.2, 0.1], atol=1e-6)
    np.testing.assert_allclose(a[:, cols["score_FPE_z"]], [0.6, 0.3], atol=1e-6)
    assert a[:, cols["relevant"]].tolist() == [0.0, 1.0]
    assert a[:, cols["predicted"]].tolist() == [1.0, 1.0]


def test_agents_without_prediction_empty_rows_and_no_stop_line():
    snap = scene(0.0, 20.0, 5.0, [(30.0, 0.0, 0.0, 5.0)])
    layout = ObservationLayout(n_agents=3)
    obs = build_observation(view_of(snap), RouteFrame(straight_map()), layout, 10.0)
    assert layout.space().contains(obs)
    np.testing.assert_array_equal(obs["agent_mask"], [1.0, 0.0, 0.0])
    cols = {name: i for i, name in enumerate(layout.agent_features)}
    assert obs["agents"][0, cols["predicted"]] == 0.0
    assert obs["agents"][0, cols["p_straight"] : cols["p_stop"] + 1].sum() == 0.0
    assert not obs["agents"][1:].any()
    assert obs["ego"][EGO_FEATURES.index("stop_line_m")] == NO_STOP_LINE_M
    assert obs["signal"][SIGNAL_STATES.index("none")] == 1.0


def test_bad_inputs_are_refused():
    snap = scene(0.0, 20.0, 5.0, [(30.0, 0.0, 0.0, 5.0)], signal="?")
    with pytest.raises(SimError, match="signal"):
        build_observation(view_of(snap), RouteFrame(straight_map()), ObservationLayout(), 10.0)
    snap = scene(0.0, 20.0, 5.0, [(30.0, 0.0, 0.0, 5.0)])
    pred = cv_prediction(snap)
    unnamed = type(pred)(pred.probs, pred.traj, pred.valid, pred.ids, mode_names=None)
    with pytest.raises(SimError, match="maneuver"):
        build_observation(
            view_of(snap, unnamed), RouteFrame(straight_map()), ObservationLayout(), 10.0
        )
    with pytest.raises(SimError, match="n_agents"):
        ObservationLayout(n_agents=0)
