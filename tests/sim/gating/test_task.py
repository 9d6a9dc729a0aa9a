"""Task relevance: the conflict probability over members and modes, the doubt band, and the
task gate's decisions (lazy test of the agents above the threshold = testing every agent)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from detectors.base import Scores
from detectors.calibration import Calibration, GateCalibration
from predictors.base import FRAME_DT_S, TF, Prediction, Z
from sim.gating.gate import Gate
from sim.gating.policies import GateInput, TaskGated, make_policy, needs_calibration
from sim.gating.task import TaskConfig, task_relevance
from sim.geometry.route import Route
from sim.planning.crossing import check_gap
from sim.planning.mode_hypotheses import mode_hypotheses
from sim.types import ConflictZone
from tests.fakes.sim import scene, straight_map

ZONES = (ConflictZone(center=np.array([110.0, 0.0]), radius_m=3.0, ego_s_m=110.0, movement="S->N"),)
ROAD = straight_map(zones=ZONES)
ROUTE = Route(ROAD.ego_route)
STOP = 3  # the "stop" maneuver: the agent stays where it is


def crossing_scene():
    """Ego at x = 70 (10 m/s, its go window on the zone ~2.5-5.5 s); agent 1 crossing from
    y = -25 northwards at 8 m/s (in the zone ~2.7-3.6 s if it goes); agent 2 a leader in the
    ego's lane; agent 3 far away, parallel, never near the zone."""
    return scene(
        0.0,
        70.0,
        10.0,
        [(110.0, -25.0, math.pi / 2, 8.0), (90.0, 0.0, 0.0, 5.0), (40.0, 30.0, 0.0, 5.0)],
    )


def prediction(snap, go: np.ndarray) -> Prediction:
    """``go (K, N)``: each member's probability that agent n goes on at its speed (mode 0);
    the rest of the mass on "stop" (it stays put)."""
    rows = np.flatnonzero(np.arange(snap.num_agents) != snap.ego)
    k, n = go.shape
    t = np.arange(1, TF + 1) * FRAME_DT_S
    vel = np.stack([np.cos(snap.heading[rows]), np.sin(snap.heading[rows])], -1)
    vel *= snap.speed[rows, None]
    moving = snap.xy[rows, None] + vel[:, None] * t[None, :, None]  # (N, T, 2)
    traj = np.repeat(snap.xy[rows, None, None], TF, axis=2).repeat(Z, axis=1)  # (N, Z, T, 2)
    traj[:, 0] = moving
    traj = np.broadcast_to(traj[None], (k, n, Z, TF, 2)).copy()
    probs = np.zeros((k, n, Z))
    probs[..., 0] = go
    probs[..., STOP] = 1.0 - go
    return Prediction(probs=probs, traj=traj, valid=np.ones(n, bool), ids=snap.ids[rows].copy())


def brute_conflict(snap, pred: Prediction, row: int, cfg: TaskConfig) -> float:
    """Conflict probability of prediction row ``row`` by the planner's own gap check, one
    hypothesis at a time (a blocked gap = a conflict)."""
    obs_row = int(np.flatnonzero(snap.ids == pred.ids[row])[0])
    hyp = mode_hypotheses(snap, pred, np.array([row]), np.array([obs_row]))
    k = pred.probs.shape[0]
    p = 0.0
    for h in range(hyp.count):
        one = hyp.subset(np.arange(hyp.count) == h)
        verdict = check_gap(snap, ROUTE, ZONES, one, float(snap.xy[snap.ego, 0]), cfg.gap)
        if not verdict.clear:
            p += pred.probs[h // Z, row, h % Z] / k
    return p


@pytest.mark.parametrize("go", [[1.0, 1.0], [0.0, 0.0], [1.0, 0.0], [0.5, 0.3], [0.008, 0.0]])
def test_conflict_probability_is_the_conflicting_mass(go):
    snap = crossing_scene()
    g = np.array([[go[0], 0.5, 0.5], [go[1], 0.5, 0.5]])
    pred = prediction(snap, g)
    cfg = TaskConfig()
    rel = np.ones(3, bool)
    tr = task_relevance(snap, ROUTE, ZONES, pred, rel, cfg)
    p = float(np.mean(go))  # the "go" hypotheses cross the zone in the ego's window
    assert tr.conflict[0] == pytest.approx(p)
    assert tr.conflict[0] == pytest.approx(brute_conflict(snap, pred, 0, cfg))
    assert tr.relevant[0] == (cfg.doubt < p < 1 - cfg.doubt)
    # the leader in the ego's lane is never in doubt here, nor the far agent (no conflict)
    assert tr.conflict[1] == 0.0 and not tr.relevant[1]
    assert tr.conflict[2] == 0.0 and not tr.relevant[2]


def test_only_relevant_agents_are_tested_and_unusable_ones_count():
    snap = crossing_scene()
    pred = prediction(snap, np.full((2, 3), 0.5))
    tr = task_relevance(snap, ROUTE, ZONES, pred, np.array([False, True, True]))
    assert not tr.relevant[0] and math.isnan(tr.conflict[0])  # not relevant: not tested
    bad = Prediction(pred.probs, pred.traj, np.array([True, True, False]), pred.ids)
    tr = task_relevance(snap, ROUTE, ZONES, bad, np.ones(3, bool))
    assert tr.relevant[2] and math.isnan(tr.conflict[2])  # fail safe
    assert tr.relevant[0]  # p = 0.5
    # without conflict zones nothing can conflict
    none = task_relevance(snap, ROUTE, (), pred, np.ones(3, bool))
    assert not none.relevant.any() and (none.conflict == 0).all()


def test_a_standing_agent_counts_when_its_hypothesis_moves():
    snap = crossing_scene()
    snap.speed[1] = 0.0  # standing at its line, predicted to go with some members
    moving = prediction(crossing_scene(), np.array([[1.0, 0.5, 0.5], [0.0, 0.5, 0.5]]))
    tr = task_relevance(snap, ROUTE, ZONES, moving, np.ones(3, bool))
    assert tr.conflict[0] == pytest.approx(0.5) and tr.relevant[0]


def _inp(snap, pred, te):
    scores = Scores(ids=pred.ids, values={"TE": np.asarray(te, float)})
    return GateInput(0.0, snap, pred, scores, np.ones(3, bool), False, ROAD, ROUTE)


def test_task_gate_alarms_only_on_an_uncertain_agent_in_doubt():
    snap = crossing_scene()
    pol = TaskGated("TE", 0.5)
    pol.reset(0)
    certain = prediction(snap, np.array([[1.0, 0.5, 0.5], [1.0, 0.5, 0.5]]))
    # the crossing agent surely conflicts, the leader and the far agent are uncertain: no alarm
    d = pol.decide(_inp(snap, certain, [0.9, 0.9, 0.9]))
    assert not d.fallback and d.reason == "nominal" and math.isnan(d.value)
    doubt = prediction(snap, np.array([[1.0, 0.5, 0.5], [0.0, 0.5, 0.5]]))
    d = pol.decide(_inp(snap, doubt, [0.9, 0.2, 0.2]))
    assert d.fallback and d.reason == "alarm" and d.agent_id == 1 and d.value == 0.9
    pol.reset(0)
    d = pol.decide(_inp(snap, doubt, [0.4, 0.9, 0.9]))  # in doubt but certain enough
    assert not d.fallback
    gated = make_policy(
        "gated:TE", thresholds={"TE": 0.5}, score_names=("TE",), dt_s=0.1
    )  # gated falls back on any relevant agent
    assert gated.decide(_inp(snap, doubt, [0.4, 0.9, 0.9])).fallback


def test_task_thresholds_and_names():
    assert needs_calibration("task:TE") and needs_calibration(" gated:DE")
    assert not needs_calibration("task:") and not needs_calibration("random:0.2")
    g = GateCalibration(thresholds={"TE": 1.0, "task:TE": 0.7}, rate=0.05)
    cal = Calibration({"TE": 0.5, "DE": 0.4}, rate=0.05, num_samples=1, gate=g)
    th = cal.policy_thresholds()
    task = make_policy("task:TE", thresholds=th, score_names=("TE", "DE"), dt_s=0.1)
    assert isinstance(task, TaskGated) and task.gate.threshold == 0.7 and task.name == "task:TE"
    de = make_policy("task:DE", thresholds=th, score_names=("TE", "DE"), dt_s=0.1)
    assert de.gate.threshold == 0.4  # no task:DE threshold: gated:DE's (per-agent here)
    from sim.errors import SimError

    with pytest.raises(SimError, match="unknown score"):
        make_policy("task:XX", thresholds=th, score_names=("TE",), dt_s=0.1)
    with pytest.raises(SimError, match="random:auto=task:TE is resolved by sweeps only"):
        make_policy("random:auto=task:TE", thresholds=th, score_names=("TE",), dt_s=0.1)
    for twin in ("random:spell", "random:spell=task:TE"):
        with pytest.raises(SimError, match=f"{twin} is resolved by sweeps only"):
            make_policy(twin, thresholds=th, score_names=("TE",), dt_s=0.1)
    with pytest.raises(SimError, match="road map"):
        snap = crossing_scene()
        pred = prediction(snap, np.full((2, 3), 0.5))
        scores = Scores(ids=pred.ids, values={"TE": np.ones(3)})
        task.decide(GateInput(0.0, snap, pred, scores, np.ones(3, bool)))


SHIPPED = Path(__file__).resolve().parents[3] / "predictors" / "weights"


def test_lazy_task_gate_equals_testing_every_agent_on_a_real_episode():
    """On every step of a short shifted episode with the shipped ensemble, the task gate's
    decision equals the gate over the full task relevance of every relevant agent."""
    from sim.experiments.spec import RunSpec, build_components
    from sim.loop.closed_loop import ClosedLoop

    spec = RunSpec("sumo_cross", overrides={"warmup_s": 30.0, "duration_s": 8.0})
    parts = build_components(spec, need_calibration=True)
    th = parts.calibration.policy_thresholds()["TE"] * 0.5  # alarms often: many lazy tests
    loop = ClosedLoop(
        spec.scenario_at(1.0), 4, "gated:TE", parts.predictor, parts.detector, parts.calibration
    )  # it computes TE
    view = loop.reset()
    lazy, full = TaskGated("TE", th, hold_s=0.0), Gate("TE", th, hold_s=0.0)
    compared = alarms = 0
    while not loop.done:
        if view.prediction is not None and view.relevant is not None:
            inp = GateInput(
                view.t_s, view.observed, view.prediction, view.scores, view.relevant,
                False, loop.road_map, loop.route,
            )  # fmt: skip
            every = task_relevance(
                view.observed, loop.route, loop.road_map.conflict_zones, view.prediction,
                view.relevant,
            ).relevant  # fmt: skip
            a = lazy.decide(inp)
            b = full.update(view.t_s, view.scores, every)
            assert (a.fallback, a.reason) == (b.fallback, b.reason)
            if a.reason == "alarm":  # the trigger is the statistic (else not computed)
                assert (a.value, a.agent_id) == (b.value, b.agent_id)
            compared += 1
            alarms += a.fallback
        view = loop.step()
    loop.finish()
    assert compared >= 40 and alarms >= 1
