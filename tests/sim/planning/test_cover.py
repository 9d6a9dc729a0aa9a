"""The fallback planner's bounded cover of sampled alternatives (sim/planning/cover.py)."""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
import pytest

import sim.planning.cover as cover_mod
from predictors.base import MANEUVERS
from sim.errors import SimError
from sim.geometry.route import Route, wrap_angle
from sim.planning.config import PlannerConfig
from sim.planning.cover import MAX_SAMPLED_ALTERNATIVES, cover_alternatives
from sim.planning.hypotheses import build_hypotheses
from tests.fakes.modes import latent_prediction
from tests.fakes.sim import scene, straight_map


def crossing_scene():
    """The ego at x = 10 heading +x; two agents ahead on and beside its route."""
    return scene(0.0, 10.0, 8.0, [(40.0, 0.0, np.pi, 4.0), (35.0, -6.0, np.pi / 2, 5.0)])


def conservative(snap, pred):
    road = straight_map()
    return build_hypotheses(
        snap,
        pred,
        conservative=True,
        config=PlannerConfig(),
        route=Route(road.ego_route),
        ego_s=float(snap.xy[0, 0]),
    )


def agents_prediction(snap, **kw):
    rows = np.arange(1, snap.num_agents)
    vel = snap.speed[rows, None] * np.stack(
        [np.cos(snap.heading[rows]), np.sin(snap.heading[rows])], -1
    )
    return latent_prediction(snap.xy[rows], vel, snap.ids[rows], **kw)


def test_aligned_predictions_are_untouched_bit_for_bit(monkeypatch):
    # a GRIP-shaped prediction (5 members x 4 named maneuvers): every alternative stays
    snap = crossing_scene()
    grip = replace(agents_prediction(snap, members=5, modes=4), mode_names=MANEUVERS)
    assert grip.modes_aligned
    got = conservative(snap, grip)
    monkeypatch.setattr(cover_mod, "MAX_SAMPLED_ALTERNATIVES", 10**6)  # no cover at all
    want = conservative(snap, grip)
    for f in fields(got):
        a, b = getattr(got, f.name), getattr(want, f.name)
        assert a.dtype == b.dtype and np.array_equal(a, b), f.name


def test_unaligned_samples_give_at_most_the_limit_per_agent(monkeypatch):
    snap = crossing_scene()
    pred = agents_prediction(snap, members=5, modes=10, spread_m=3.0, aligned=False)
    hyp = conservative(snap, pred)
    for agent in (1, 2):
        alt = (hyp.agent_id == agent) & ~hyp.primary
        assert 1 <= alt.sum() <= MAX_SAMPLED_ALTERNATIVES
    monkeypatch.setattr(cover_mod, "MAX_SAMPLED_ALTERNATIVES", 10**6)
    full = conservative(snap, pred)
    assert (~full.primary).sum() > (~hyp.primary).sum()  # 5 x 10 draws per agent before


def test_every_dropped_sample_lies_inside_a_kept_one_grown_by_its_margin(monkeypatch):
    snap = crossing_scene()
    pred = agents_prediction(snap, members=5, modes=10, spread_m=3.0, aligned=False)
    hyp = conservative(snap, pred)
    monkeypatch.setattr(cover_mod, "MAX_SAMPLED_ALTERNATIVES", 10**6)
    full = conservative(snap, pred)
    for i in np.flatnonzero(~full.primary):
        mine = np.flatnonzero((hyp.agent_id == full.agent_id[i]) & ~hyp.primary)
        half_diag = 0.5 * np.hypot(*full.size[i])
        d = np.linalg.norm(hyp.xy[mine] - full.xy[i], axis=-1)  # (R, F)
        turn = np.abs(wrap_angle(hyp.heading[mine] - full.heading[i]))
        covered = (full.margin[i] + d + half_diag * turn <= hyp.margin[mine] + 1e-9).all(1)
        assert covered.any(), f"alternative {i} of agent {full.agent_id[i]} is not covered"


def test_a_rare_crossing_sample_is_kept_as_itself():
    # agent 1 beside the route: 49 draws drive away from it; one improbable draw (member 4,
    # mode 9) turns across the ego's route. Farthest-point keeps that draw as it is.
    snap = scene(0.0, 10.0, 8.0, [(40.0, -8.0, -np.pi / 2, 4.0)])
    pred = agents_prediction(snap, members=5, modes=10, spread_m=0.3, aligned=False)
    traj, probs = pred.traj.copy(), pred.probs.copy()
    t = np.arange(1, 7)[:, None] * 0.5
    traj[4, 0, 9] = np.array([40.0, -8.0]) + t * np.array([0.0, 5.0])  # north, over y = 0
    probs[4, 0] = probs[4, 0] * 0.9
    probs[4, 0, 9] = 0.06  # just above prob_eps
    probs[4, 0] /= probs[4, 0].sum()
    pred = replace(pred, traj=traj, probs=probs)
    hyp = conservative(snap, pred)
    assert hyp.count <= 1 + MAX_SAMPLED_ALTERNATIVES
    kept = [np.array_equal(x[1:], traj[4, 0, 9]) for x in hyp.xy]
    assert any(kept)


def test_cover_of_known_points():
    # one agent, five alternatives on a line (x = 0, 1, 2, 10, 11 m at every frame), two
    # representatives: the most probable (x = 1) and the farthest from it (x = 11)
    x = np.array([0.0, 1.0, 2.0, 10.0, 11.0])
    xy = np.zeros((1, 5, 3, 2))
    xy[0, :, :, 0] = x[:, None]
    mass = np.array([[0.1, 0.5, 0.1, 0.2, 0.1]])
    keep, margin = cover_alternatives(
        xy,
        np.ones((1, 5), bool),
        mass,
        np.zeros((1, 5, 3)),
        np.array([[4.0, 2.0]]),
        np.full((1, 3), 0.25),
        limit=2,
    )
    assert keep[0].tolist() == [False, True, False, False, True]
    np.testing.assert_allclose(margin[0, 1], 0.25 + 1.0)  # covers x = 0 and 2
    np.testing.assert_allclose(margin[0, 4], 0.25 + 1.0)  # covers x = 10
    np.testing.assert_allclose(margin[0, [0, 2, 3]], 0.25)  # dropped: unchanged


def test_small_sets_and_bad_limits():
    xy = np.zeros((2, 3, 4, 2))
    ok = np.array([[True, True, False], [True, False, False]])
    keep, margin = cover_alternatives(
        xy, ok, np.ones((2, 3)), np.zeros((2, 3, 4)), np.ones((2, 2)), np.zeros((2, 4))
    )
    assert np.array_equal(keep, ok) and (margin == 0).all()
    with pytest.raises(SimError, match="limit >= 1"):
        cover_alternatives(xy, ok, np.ones((2, 3)), xy[..., 0], np.ones((2, 2)), xy[:, 0, :, 0], 0)
