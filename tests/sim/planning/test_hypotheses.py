"""The planners' hypotheses: the projection kept per route (and what invalidates it), and
the reach filter of gap acceptance, which extends only the hypotheses not already near."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from predictors.base import TF
from sim.geometry.route import Route
from sim.planning.config import PlannerConfig
from sim.planning.hypotheses import Hypotheses, build_hypotheses
from sim.planning.trajectories import extend
from tests.fakes.sim import cv_prediction, scene


def _hypotheses(rng: np.random.Generator, n_h: int) -> Hypotheses:
    start = rng.uniform([-20.0, -30.0], [120.0, 30.0], size=(n_h, 1, 2))
    vel = rng.normal(scale=5.0, size=(n_h, 1, 2))
    xy = start + vel * (np.arange(TF + 1) * 0.5)[None, :, None]
    return Hypotheses(
        xy=xy,
        heading=rng.uniform(-np.pi, np.pi, size=(n_h, TF + 1)),
        size=np.tile([4.5, 1.8], (n_h, 1)),
        margin=np.zeros((n_h, TF + 1)),
        agent_id=np.arange(n_h),
        primary=rng.random(n_h) < 0.5,
    )


def _same(a: tuple, b: tuple) -> bool:
    return all(x.tobytes() == y.tobytes() for x, y in zip(a, b, strict=True))


def test_projection_is_kept_per_route_object_and_redone_for_another():
    """A kept projection serves only the route object it was made on: another route, or
    another window of the same route, gets its own (and replaces the kept one)."""
    hyp = _hypotheses(np.random.default_rng(3), 12)
    straight = Route(np.array([[0.0, 0.0], [100.0, 0.0]]))
    bent = Route(np.array([[0.0, 0.0], [50.0, 0.0], [80.0, 30.0]]))
    window = straight.window(20.0, 60.0)
    for route in (straight, bent, window, straight):
        got = hyp.projection(route)
        assert _same(got, route.project(hyp.xy))
        assert hyp.kept_projection is not None and hyp.kept_projection[0] is route
    assert not _same(hyp.projection(bent), straight.project(hyp.xy))


def test_subset_carries_its_rows_of_the_kept_projection():
    hyp = _hypotheses(np.random.default_rng(4), 20)
    route = Route(np.array([[0.0, 0.0], [60.0, 0.0], [90.0, 25.0]]))
    assert hyp.subset(hyp.primary).kept_projection is None  # nothing kept: nothing carried
    hyp.projection(route)
    sub = hyp.subset(hyp.primary)
    assert sub.kept_projection is not None and sub.kept_projection[0] is route
    assert _same(sub.projection(route), route.project(sub.xy))
    other = Route(np.array([[0.0, 5.0], [100.0, 5.0]]))
    assert _same(sub.projection(other), other.project(sub.xy))


def test_a_copy_with_other_positions_does_not_inherit_the_projection():
    """``dataclasses.replace`` makes new hypotheses: the kept projection (not a field) of
    the old positions does not come along."""
    hyp = _hypotheses(np.random.default_rng(6), 8)
    route = Route(np.array([[0.0, 0.0], [100.0, 0.0]]))
    hyp.projection(route)
    moved = replace(hyp, xy=hyp.xy + np.array([3.0, 4.0]))
    assert moved.kept_projection is None
    assert _same(moved.projection(route), route.project(moved.xy))
    assert not _same(moved.projection(route), hyp.projection(route))


def test_reach_filter_keeps_what_the_full_extension_would_keep():
    """With ``reach_s`` a hypothesis stays when its trajectory, extended at its last
    velocity, comes near the route window: extending only those not already near within
    the horizon keeps the same ones as extending all (agents off the route that head
    towards it, away from it, or stand)."""
    rng = np.random.default_rng(8)
    config = PlannerConfig()
    route = Route(np.array([[0.0, 0.0], [200.0, 0.0]])).window(10.0, 70.0)
    extended = 0  # cases where the extension kept more than the horizon alone
    for _ in range(40):
        n = int(rng.integers(1, 25))
        others = [
            (
                # within the hypotheses' reach of the ego (50 m), off its lane
                float(rng.uniform(0.0, 50.0)),
                float(rng.choice([-1.0, 1.0]) * rng.uniform(5.0, 35.0)),
                float(rng.uniform(-np.pi, np.pi)),
                float(rng.choice([0.0, rng.uniform(0.5, 14.0)])),
            )
            for _ in range(n)
        ]
        snap = scene(0.0, 20.0, 5.0, others)
        pred = cv_prediction(snap)
        got = build_hypotheses(
            snap, pred, conservative=False, config=config, route=route, ego_s=20.0, reach_s=10.0
        )
        every = build_hypotheses(
            snap, pred, conservative=False, config=config, route=route, ego_s=20.0, reach_s=None
        )
        # the nominal hypotheses before the filter are one per agent (the ensemble mean);
        # without reach_s the filter keeps those near within the horizon
        all_xy = np.stack([np.concatenate([snap.xy[i][None], pred.traj[0, i - 1, 0]]) for i in
                           range(1, snap.num_agents)])  # fmt: skip
        near = route.near(extend(all_xy, 10.0), 10.0).any(axis=1)
        assert got.agent_id.tolist() == snap.ids[1:][near].tolist()
        assert set(every.agent_id.tolist()) <= set(got.agent_id.tolist())
        extended += got.count > every.count
    assert extended >= 5
