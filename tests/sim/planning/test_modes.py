"""The planners on predictions with Z = 10 unnamed modes, sampled trajectories and other
horizons (the shape of a Trajectron++ or PGP output)."""

from __future__ import annotations

import numpy as np
import pytest

from sim.errors import SimError
from sim.geometry.route import Route
from sim.planning.hypotheses import build_hypotheses
from sim.planning.planner import PlannerConfig, fallback_planner, nominal_planner
from sim.types import GateDecision
from tests.fakes.modes import latent_prediction
from tests.fakes.sim import scene, straight_map

NOMINAL = GateDecision(fallback=False)


def predict(snap, **kw):
    """The latent prediction of every agent but the ego, from its true motion."""
    rows = np.arange(1, snap.num_agents)
    vel = snap.speed[rows, None] * np.stack(
        [np.cos(snap.heading[rows]), np.sin(snap.heading[rows])], -1
    )
    return latent_prediction(snap.xy[rows], vel, snap.ids[rows], **kw)


def hypotheses(snap, pred, conservative):
    road = straight_map()
    cfg = PlannerConfig()
    route = Route(road.ego_route)
    return build_hypotheses(
        snap, pred, conservative=conservative, config=cfg, route=route, ego_s=float(snap.xy[0, 0])
    )


def test_ten_mode_hypotheses_follow_the_top_mode_and_keep_the_likely_alternatives():
    snap = scene(0.0, 10.0, 8.0, [(40.0, 0.0, np.pi, 4.0)])  # oncoming on the route
    pred = predict(snap)  # K = 1, Z = 10, T = 6, 12 samples
    assert pred.num_modes == 10 and pred.samples is not None
    nominal = hypotheses(snap, pred, conservative=False)
    assert nominal.count == 1 and nominal.xy.shape == (1, 7, 2)
    np.testing.assert_array_equal(nominal.xy[0, 0], snap.xy[1])
    np.testing.assert_array_equal(nominal.xy[0, 1:], pred.top_traj()[0])
    assert pred.top_mode()[0] == 5  # the middle mode is the most probable
    cons = hypotheses(snap, pred, conservative=True)
    # primary + every mode above prob_eps (0.05): modes 1..9 (mode 0 has 0.045)
    assert pred.probs[0, 0, 0] < 0.05 < pred.probs[0, 0, 1:].min()
    assert cons.count == 1 + 9 and cons.primary.sum() == 1


def test_longer_horizon_gives_longer_hypotheses_constant_velocity_ones_too():
    snap = scene(0.0, 10.0, 8.0, [(40.0, 0.0, np.pi, 4.0), (45.0, 0.5, 0.0, 0.0)])
    pred = predict(snap, horizon=8).select(np.array([0]))  # the parked agent is not predicted
    hyp = hypotheses(snap, pred, conservative=True)
    assert hyp.xy.shape[1:] == (9, 2) and hyp.margin.shape[1] == 9
    parked = hyp.agent_id == 2
    assert parked.sum() == 1
    np.testing.assert_allclose(hyp.xy[parked][0], np.tile([45.0, 0.5], (9, 1)))


def test_a_horizon_shorter_than_the_plan_is_refused_and_unaligned_modes_use_member_tops():
    snap = scene(0.0, 10.0, 8.0, [(40.0, 0.0, np.pi, 4.0)])
    with pytest.raises(SimError, match="covers 2 s, less than the planner's horizon_s 3 s"):
        hypotheses(snap, predict(snap, horizon=4), conservative=False)
    assert hypotheses(snap, predict(snap, members=3, aligned=True), conservative=True).count > 1
    # unaligned latent modes: the primary hypothesis is the mean of each member's own most
    # probable mode trajectory
    pred = predict(snap, members=3)
    assert not pred.modes_aligned
    hyp = hypotheses(snap, pred, conservative=False)
    row = int(np.flatnonzero(pred.ids == 1)[0])
    tops = pred.traj[np.arange(3), row, pred.probs[:, row].argmax(axis=-1)]  # (K, T, 2)
    primary = hyp.xy[(hyp.agent_id == 1) & hyp.primary][0]
    np.testing.assert_allclose(primary[1:], tops.mean(axis=0))
    assert hypotheses(snap, pred, conservative=True).count > 1


@pytest.mark.parametrize("make", [nominal_planner, fallback_planner])
def test_planners_stop_behind_an_obstacle_predicted_by_an_unaligned_ensemble(make):
    obstacle = (60.0, 0.0, 0.0, 0.0)
    planner, road = make(), straight_map()
    x, v, dt = 10.0, 10.0, 0.1
    planner.reset()
    for i in range(150):
        snap = scene(i * dt, x, v, [obstacle])
        res = planner.plan(snap, road, predict(snap, members=3), NOMINAL)
        v = max(0.0, v + res.accel_mps2 * dt)
        x += v * dt
    assert v < 0.05 and x + 2.25 < 60.0 - 2.25


@pytest.mark.parametrize("make", [nominal_planner, fallback_planner])
def test_planners_stop_behind_an_obstacle_predicted_with_ten_modes(make):
    obstacle = (60.0, 0.0, 0.0, 0.0)
    planner, road = make(), straight_map()
    x, v, dt = 10.0, 10.0, 0.1
    planner.reset()
    for i in range(150):
        snap = scene(i * dt, x, v, [obstacle])
        res = planner.plan(snap, road, predict(snap, members=3, aligned=True), NOMINAL)
        v = max(0.0, v + res.accel_mps2 * dt)
        x += v * dt
    assert v < 0.05, "the ego must come to rest behind the obstacle"
    assert x + 2.25 < 60.0 - 2.25
