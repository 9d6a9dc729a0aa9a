"""Relevance on any modes and horizon; the oracle needs named maneuvers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim.errors import SimError
from sim.gating.gate import relevant_agents
from sim.gating.policies import GateInput, make_policy
from sim.geometry.route import Route
from tests.fakes.modes import latent_prediction
from tests.fakes.sim import cv_prediction, scene, straight_map


def test_relevance_reads_any_mode_of_a_ten_mode_eight_frame_prediction():
    # both agents drive along +x at 6 m/s beside the route; the outermost mode bends 3.6 m
    # toward it by the last frame: agent 1's (7 m away) comes within the 4 m distance at
    # frames 7 and 8 only, beyond the four-maneuver horizon TF = 6; agent 2's (10 m) never
    snap = scene(0.0, 0.0, 8.0, [(10.0, -7.0, 0.0, 6.0), (30.0, -10.0, 0.0, 6.0)])
    vel = np.array([[6.0, 0.0], [6.0, 0.0]])
    pred = latent_prediction(snap.xy[1:], vel, snap.ids[1:], horizon=8, spread_m=0.8)
    route = Route(straight_map().ego_route)
    assert relevant_agents(snap, route, pred).tolist() == [True, False]
    first6 = dataclasses.replace(pred, traj=pred.traj[:, :, :, :6], samples=None)
    assert relevant_agents(snap, route, first6).tolist() == [False, False]
    pred.traj[0, 0, :] = np.nan  # a non-finite agent is never relevant, nothing raises
    assert relevant_agents(snap, route, pred).tolist() == [False, False]


def test_oracle_refuses_unnamed_modes_and_reads_named_ones():
    snap = scene(0.0, 0.0, 8.0, [(20.0, 0.0, 0.0, 6.0)])
    oracle = make_policy("oracle", thresholds=None, score_names=(), dt_s=0.1)
    oracle.reset(0)
    latent = latent_prediction(snap.xy[1:], np.array([[6.0, 0.0]]), snap.ids[1:])
    with pytest.raises(SimError, match="predicts 10 other modes"):
        oracle.decide(GateInput(0.0, snap, latent, None, np.array([True])))
    # the route maneuver of the fake scene is 0 (straight); a "left" guess is wrong
    left = cv_prediction(snap, maneuver=1)
    d = oracle.decide(GateInput(0.0, snap, left, None, np.array([True])))
    assert d.fallback and d.reason == "oracle" and d.agent_id == 1
    straight = cv_prediction(snap, maneuver=0)
    assert not oracle.decide(GateInput(0.1, snap, straight, None, np.array([True]))).fallback
