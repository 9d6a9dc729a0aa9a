"""The planners on constructed scenes: stop for obstacles, stop at red, yield under doubt."""

from __future__ import annotations

import numpy as np
import pytest

from predictors.base import TF
from sim.geometry.route import Route
from sim.planning.hypotheses import Hypotheses
from sim.planning.planner import PlannerConfig, fallback_planner, nominal_planner
from sim.planning.route_footprints import on_route
from sim.types import ConflictZone, GateDecision
from tests.fakes.sim import cv_prediction, scene, straight_map

NOMINAL = GateDecision(fallback=False)


RULES = PlannerConfig(crossing_rules=True)
NO_RULES = PlannerConfig(crossing_rules=False)
"""Issue 16's crossing rules on (gap acceptance, minimal-risk fallback)."""


def drive(planner, road, ego_x, ego_v, others=(), signal="", seconds=12.0, predict=True):
    """Integrate the ego as a point mass on the planner's commands; others stand still."""
    x, v, dt = ego_x, ego_v, 0.1
    accels, xs = [], []
    planner.reset()
    for i in range(round(seconds / dt)):
        snap = scene(i * dt, x, v, list(others), signal)
        pred = cv_prediction(snap) if predict and others else None
        res = planner.plan(snap, road, pred, NOMINAL)
        v = max(0.0, v + res.accel_mps2 * dt)
        x += v * dt
        accels.append(res.accel_mps2)
        xs.append(x)
    return x, v, np.array(accels), np.array(xs)


def test_free_road_accelerates_to_target_and_respects_comfort():
    cfg = PlannerConfig(target_speed_mps=10.0)
    x, v, acc, _ = drive(nominal_planner(cfg), straight_map(), 5.0, 0.0, seconds=10.0)
    assert abs(v - 10.0) < 0.3
    assert acc.max() <= cfg.accel_max_mps2 + 1e-9
    assert acc.min() >= -cfg.comfort_decel_mps2 - 1e-9


def test_stops_for_stationary_obstacle_on_route():
    obstacle = (60.0, 0.0, 0.0, 0.0)
    road = straight_map()
    x, v, acc, xs = drive(nominal_planner(), road, 10.0, 10.0, [obstacle], seconds=12.0)
    gap = 60.0 - 2.25 - (x + 2.25)
    assert v < 0.05, "the ego must come to rest behind the obstacle"
    assert 0.5 < gap < 6.0
    assert np.all(xs + 2.25 < 60.0 - 2.25)  # never touched it


def test_stops_for_obstacle_without_prediction_constant_velocity():
    obstacle = (60.0, 0.3, 0.0, 0.0)
    x, v, _, _ = drive(nominal_planner(), straight_map(), 10.0, 10.0, [obstacle], predict=False)
    assert v < 0.05 and x + 2.25 < 60.0 - 2.25


def test_ignores_agent_off_the_route():
    parked = (60.0, 6.0, 0.0, 0.0)  # a lane away
    x, v, _, _ = drive(nominal_planner(), straight_map(), 10.0, 10.0, [parked], seconds=8.0)
    assert x > 80.0 and v > 9.0


def test_stops_at_red_light_and_goes_on_green():
    road = straight_map(stop_s=80.0)
    planner = nominal_planner()
    x, v, _, xs = drive(planner, road, 20.0, 10.0, signal="r", seconds=15.0)
    assert v < 0.05
    assert 80.0 - 4.0 < x + 2.25 <= 80.0
    x2, v2, _, _ = drive(planner, road, x, 0.0, signal="G", seconds=5.0)
    assert x2 + 2.25 > 80.0 and v2 > 3.0


@pytest.mark.parametrize("make", [nominal_planner, fallback_planner])
def test_a_queue_is_approached_with_time_to_collision_above_the_breach(make):
    """The ego at 10 m/s, 45 m behind a standing car: it stops behind it, and its time to
    collision (bumper gap over closing speed, as SUMO's SSM device defines it for a
    follower) never falls below 1.5 s (sumo_cross's queues, whose tails the predictions
    showed still moving, brought the ego to 1.3 s at 4.5 m/s before the TTC rule)."""
    x, _, _, xs = drive(make(), straight_map(), 10.0, 10.0, [(60.0, 0.0, 0.0, 0.0)], seconds=15.0)
    speeds = np.diff(np.concatenate([[10.0], xs])) / 0.1
    gaps = 60.0 - 2.25 - (xs + 2.25)
    moving = speeds > 0.05
    assert np.min(gaps[moving] / speeds[moving]) >= 1.5
    assert speeds[-1] < 0.05 and 0.5 < gaps[-1] < 6.0


def test_yellow_too_close_to_stop_goes_through():
    road = straight_map(stop_s=50.0)
    # 3 m before the line at 10 m/s: cannot stop comfortably, so it keeps going
    x, v, _, _ = drive(nominal_planner(), road, 50.0 - 2.25 - 3.0, 10.0, signal="y", seconds=2.0)
    assert x + 2.25 > 50.0 and v > 8.0


def test_fallback_yields_before_zone_a_crossing_agent_reaches():
    zone = ConflictZone(center=np.array([70.0, 0.0]), radius_m=3.0, ego_s_m=70.0, movement="S->N")
    road = straight_map(zones=(zone,))
    # a car crossing the ego route from the south at 6 m/s, 15 m away from the zone
    crosser = (70.0, -15.0, np.pi / 2, 6.0)
    snap = scene(0.0, 40.0, 10.0, [crosser])
    pred = cv_prediction(snap)
    # without the crossing rules (the yielding rule and the agent check alone)
    fb = fallback_planner(NO_RULES).plan(snap, road, pred, GateDecision(fallback=True))
    nom = nominal_planner(NO_RULES).plan(snap, road, pred, NOMINAL)
    assert fb.reason in ("yield", "agent")
    assert fb.planned_s_m[-1] + 2.25 <= 70.0 - 3.0
    # the nominal plan keeps 2 s of time to collision to the crosser in its corridor: it
    # holds back at least as far (not further) than the fallback
    assert fb.planned_s_m[-1] <= nom.planned_s_m[-1]
    # with the crossing rules the nominal planner too waits before the junction: the crosser
    # reaches the zone while the ego would cross it (gap acceptance over the whole crossing)
    nom = nominal_planner(RULES).plan(snap, road, pred, NOMINAL)
    assert nom.reason == "gap"
    assert nom.planned_s_m[-1] + 2.25 <= 70.0 - 3.0


def test_nominal_waits_for_the_gap_then_crosses():
    zone = ConflictZone(center=np.array([70.0, 0.0]), radius_m=3.0, ego_s_m=70.0, movement="S->N")
    road = straight_map(zones=(zone,))
    planner = nominal_planner(RULES)
    planner.reset()
    x, v, crosser_y, t = 40.0, 8.0, -20.0, 0.0
    entered_at_y = None
    for _ in range(200):  # 20 s at 0.1 s
        snap = scene(t, x, v, [(70.0, crosser_y, np.pi / 2, 6.0)])
        plan = planner.plan(snap, road, cv_prediction(snap), NOMINAL)
        v = max(0.0, v + plan.accel_mps2 * 0.1)
        x += v * 0.1
        crosser_y += 6.0 * 0.1
        t += 0.1
        if entered_at_y is None and x + 2.25 > 67.0:
            entered_at_y = crosser_y
    assert entered_at_y is not None and entered_at_y > 3.0  # entered after the crosser passed
    assert x > 80.0  # and crossed


def test_fallback_slower_in_junction():
    cfg = PlannerConfig(target_speed_mps=12.0, junction_speed_mps=5.0)
    zone = ConflictZone(center=np.array([110.0, 0.0]), radius_m=10.0, ego_s_m=110.0)
    road = straight_map(zones=(zone,))
    _, _, _, xs = drive(fallback_planner(cfg), road, 40.0, 12.0, seconds=9.0)
    v = np.diff(xs) / 0.1
    inside = (xs[1:] + 2.25 > 100.0) & (xs[1:] + 2.25 < 120.0)
    assert inside.any() and v[inside].max() <= 5.0 + 0.05


def test_emergency_when_nothing_is_feasible():
    blocker = (17.0, 0.0, 0.0, 0.0)  # right in front, too close for any comfortable stop
    snap = scene(0.0, 10.0, 10.0, [blocker])
    res = nominal_planner().plan(snap, straight_map(), cv_prediction(snap), NOMINAL)
    assert res.reason == "emergency" and res.accel_mps2 <= -6.0 + 1e-9


def test_fallback_goes_once_the_zone_is_clear():
    """Cautious, not frozen: a crosser that has passed the zone does not hold the ego."""
    zone = ConflictZone(center=np.array([70.0, 0.0]), radius_m=3.0, ego_s_m=70.0, movement="S->N")
    road = straight_map(zones=(zone,))
    gone = (70.0, 12.0, np.pi / 2, 6.0)  # north of the route, driving away from it
    x, v, _, _ = drive(fallback_planner(), road, 40.0, 8.0, [gone], seconds=8.0)
    assert x - 2.25 > 73.0 and v > 3.0  # through the zone and on


def test_fallback_keeps_out_while_a_crosser_comes():
    """The same crosser, approaching (in this frozen scene always 10 m away): the fallback
    keeps out of the zone and stands before it."""
    zone = ConflictZone(center=np.array([70.0, 0.0]), radius_m=3.0, ego_s_m=70.0, movement="S->N")
    road = straight_map(zones=(zone,))
    coming = (70.0, -10.0, np.pi / 2, 6.0)  # 10 m south of the zone, heading for it
    _, v, _, xs = drive(fallback_planner(), road, 40.0, 8.0, [coming], seconds=10.0)
    assert np.all(xs + 2.25 <= 70.0 - 3.0 + 1e-6)  # never entered while it was coming
    assert v < 0.05 and xs[-1] + 2.25 > 70.0 - 3.0 - 4.0  # stands close before it


def _reference_profiles(planner, s0, v0, caps, half_len):
    """The candidate profiles stepped one 0.1 s step at a time, every row with the same
    rule (the straightforward form of ``SpeedPlanner.profiles``)."""
    c = planner.config
    dt, cd = c.dt_s, c.comfort_decel_mps2
    n_c, n_t = planner.accels.size, planner.times.size
    cruise = c.target_speed_mps
    stretches = []
    for lo, hi, cap_z in caps:
        if lo == -np.inf and hi == np.inf:
            cruise = min(cruise, cap_z)
        else:
            stretches.append((lo, hi, cap_z * cap_z))
    steps = np.arange(1, n_t) * (c.jerk_max_mps3 * dt)
    a0 = planner._last_accel
    acc = a0 + np.clip((planner.accels - a0)[:, None], -steps[None], steps[None])
    acc[-1] = planner.accels[-1]
    dv = acc * dt
    v, s = np.empty((n_c, n_t)), np.empty((n_c, n_t))
    v[:, 0], s[:, 0] = v0, s0
    for i in range(1, n_t):
        v_prev, s_prev = v[:, i - 1], s[:, i - 1]
        cap = cruise
        for lo, hi, cap2 in stretches:
            front = s_prev + (half_len + dt * v_prev)
            reach = np.sqrt(cap2 + 2.0 * cd * np.maximum(0.0, lo - front))
            cap = np.where(front < hi, np.minimum(cap, reach), cap)
        upper = np.maximum(cap, v_prev - cd * dt)
        v[:, i] = np.minimum(np.maximum(v_prev + dv[:, i - 1], 0.0), upper)
        v[-1, i] = max(0.0, v_prev[-1] + dv[-1, i - 1])  # emergency: no cap
        s[:, i] = s_prev + 0.5 * dt * (v[:, i] + v_prev)
    return v, s


def test_profiles_equal_the_step_by_step_rule_bit_for_bit():
    rng = np.random.default_rng(5)
    for conservative in (False, True):
        planner = fallback_planner() if conservative else nominal_planner()
        for _ in range(300):
            planner._last_accel = float(rng.uniform(-6.0, 2.5))
            v0 = float(rng.choice([0.0, rng.uniform(0.0, 16.0)]))
            caps = [(-np.inf, np.inf, float(rng.uniform(5.0, 16.0)))]
            if rng.random() < 0.7:  # a junction stretch ahead, around or behind the ego
                lo = float(rng.uniform(40.0, 260.0))
                hi = lo + float(rng.uniform(5.0, 100.0))
                caps.append((lo, hi, float(rng.uniform(2.0, 8.0))))
            got = planner.profiles(100.0, v0, caps, 2.3)
            want = _reference_profiles(planner, 100.0, v0, caps, 2.3)
            np.testing.assert_array_equal(got[0], want[0])
            np.testing.assert_array_equal(got[1], want[1])
    # inside a junction stretch for the whole horizon (a constant cap), and approaching one
    planner = fallback_planner()
    for v0, lo in ((4.0, 90.0), (12.0, 90.0), (8.0, 120.0), (0.0, 103.0)):
        caps = [(-np.inf, np.inf, 13.9), (lo, 200.0, 5.0)]
        got, want = (
            planner.profiles(100.0, v0, caps, 2.3),
            _reference_profiles(planner, 100.0, v0, caps, 2.3),
        )
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])


def _starting_crosser(ego_x: float, crosser_speed: float, kind: int = 0, stop_s: float = 100.0):
    """The ego at ``ego_x`` (3 m/s, stop line at ``stop_s``, junction around 110 m) and a
    road user at (112, -4) facing the route, predicted to cross it at 3 m/s starting now."""
    snap = scene(0.0, ego_x, 3.0, [(112.0, -4.0, np.pi / 2, crosser_speed)], signal="g")
    snap.kind[1] = kind
    pred = cv_prediction(snap)
    t = np.arange(1, pred.traj.shape[3] + 1) * 0.5
    pred.traj[..., 1] = -4.0 + 3.0 * t  # (K, 1, Z, TF): across the route at t = 1.3 s
    return snap, straight_map(stop_s=stop_s), pred


def _first_accel(planner, snap, road, pred) -> float:
    planner.reset()
    return planner.plan(snap, road, pred, NOMINAL).accel_mps2


def test_committed_ego_clears_the_junction_past_a_waiting_vehicle():
    # In the junction (front past the stop line) a vehicle standing beside the route waits
    # for the ego: its predicted start does not stop the ego (else both wait for the other).
    inside = _first_accel(nominal_planner(), *_starting_crosser(103.0, crosser_speed=0.0))
    assert inside >= 0.0
    # the same vehicle already moving, a waiting pedestrian, or the ego (same place) still
    # before its stop line: the predicted crossing counts, and the ego brakes
    moving = _first_accel(nominal_planner(), *_starting_crosser(103.0, crosser_speed=1.0))
    walker = _first_accel(nominal_planner(), *_starting_crosser(103.0, 0.0, kind=5))
    before = _first_accel(nominal_planner(), *_starting_crosser(103.0, 0.0, stop_s=106.0))
    assert moving < 0.0 and walker < 0.0 and before < 0.0
    # the fallback planner shares the rule
    assert _first_accel(fallback_planner(), *_starting_crosser(103.0, 0.0)) >= 0.0


def test_profiles_keep_the_sign_of_zero_speeds():
    """The float and running-sum paths choose between equal operands as numpy does: every
    speed equals the step-by-step rule bit for bit, +0.0 included (no -0.0 appears)."""
    rng = np.random.default_rng(8)
    planner = nominal_planner()
    for _ in range(200):
        planner._last_accel = float(rng.choice([0.0, -3.0, 2.0, rng.uniform(-6.0, 2.5)]))
        v0 = float(rng.choice([0.0, 0.05, rng.uniform(0.0, 16.0)]))
        caps = [(-np.inf, np.inf, float(rng.choice([v0, rng.uniform(5.0, 16.0)])))]
        got = planner.profiles(100.0, v0, caps, 2.3)
        want = _reference_profiles(planner, 100.0, v0, caps, 2.3)
        assert got[0].tobytes() == want[0].tobytes()
        assert got[1].tobytes() == want[1].tobytes()


def _reference_agent_ok(planner, s, v, hyp, route, ego_size):
    """The agent check written plainly: every (candidate, hypothesis, time) at once."""
    c = planner.config
    fp = on_route(hyp, route, planner.times)
    half_len, half_wid = 0.5 * ego_size[0], 0.5 * ego_size[1]
    lat_grow = np.minimum(fp.margin, c.max_lateral_margin_m)
    in_corridor = np.abs(fp.d) < half_wid + fp.lat + c.lat_margin_m + lat_grow
    ego_rear = s - half_len
    headway = c.fallback_headway_s if planner.conservative else c.headway_s
    ego_front = s + half_len + c.long_margin_m + headway * v  # (C, T)
    # the TTC rule: the gap covers ttc_keep_s of the ego's closing speed on the agent's
    # along-route motion (central differences; an agent coming towards the ego: standing)
    agent_v = np.maximum(np.gradient(fp.s, c.dt_s, axis=1), 0.0)  # (H, T)
    closing = np.maximum(v[:, None] - agent_v[None], 0.0)  # (C, H, T)
    ego_front = np.maximum(ego_front[:, None], (s + half_len)[:, None] + c.ttc_keep_s * closing)
    long_t = fp.margin + (c.fallback_margin_m if planner.conservative else 0.0)
    a_lo, a_hi = fp.s - fp.ext - long_t, fp.s + fp.ext + long_t
    ahead = fp.s[None] >= ego_rear[:, None]
    overlap = (a_lo[None] <= ego_front) & (a_hi[None] >= ego_rear[:, None])
    return ~np.any(overlap & ahead & in_corridor[None], axis=(1, 2))


def test_agent_check_equals_its_plain_definition():
    rng = np.random.default_rng(9)
    route = Route(np.array([[0.0, 0.0], [60.0, 0.0], [90.0, 25.0], [90.0, 80.0]]))
    for conservative in (False, True):
        planner = fallback_planner() if conservative else nominal_planner()
        for _ in range(150):
            n_h = int(rng.integers(1, 30))
            start = rng.uniform([20.0, -15.0], [100.0, 30.0], size=(n_h, 1, 2))
            vel = rng.normal(scale=4.0, size=(n_h, 1, 2)) * rng.integers(0, 2, size=(n_h, 1, 1))
            xy = start + vel * (np.arange(TF + 1) * 0.5)[None, :, None]
            hyp = Hypotheses(
                xy=xy,
                heading=rng.uniform(-np.pi, np.pi, size=(n_h, TF + 1)),
                size=rng.uniform([0.5, 0.5], [12.0, 2.6], size=(n_h, 2)),
                margin=rng.uniform(0.0, 2.0, size=(n_h, TF + 1)) * rng.integers(0, 2),
                agent_id=np.arange(n_h),
            )
            planner._last_accel = float(rng.uniform(-3.0, 2.0))
            v, s = planner.profiles(30.0, float(rng.uniform(0.0, 12.0)), [], 2.3)
            ego_size = np.array([4.6, 1.9])
            got = planner._agent_ok(s, v, hyp, route, ego_size, planner.conservative)
            want = _reference_agent_ok(planner, s, v, hyp, route, ego_size)
            np.testing.assert_array_equal(got, want)


def test_fallback_inside_the_junction_clears_it_rather_than_stopping_in_a_zone():
    """Triggered with the ego's front already in a zone: crossing traffic predicted to arrive
    after the ego has left does not make the fallback stop inside (its wider margins alone
    would), and it keeps at least its speed up to the creep cap."""
    zone = ConflictZone(center=np.array([70.0, 0.0]), radius_m=3.0, ego_s_m=70.0, movement="S->N")
    road = straight_map(stop_s=66.0, zones=(zone,))
    crosser = (70.0, -13.0, np.pi / 2, 5.0)  # in the ego's corridor after ~1.9 s
    x, v, _, xs = drive(fallback_planner(RULES), road, 66.5, 5.0, others=[crosser], seconds=3.0)
    assert xs[18] - 2.25 > 73.0  # the rear is out of the zone within 1.9 s
    speeds = np.diff(xs) / 0.1
    assert speeds[:18].min() >= 4.9


def test_fallback_in_the_junction_still_stops_for_an_obstacle_ahead():
    zone = ConflictZone(center=np.array([70.0, 0.0]), radius_m=3.0, ego_s_m=70.0, movement="S->N")
    road = straight_map(stop_s=66.0, zones=(zone,))
    blocker = (80.0, 0.0, 0.0, 0.0)  # a vehicle standing in the ego's lane just ahead
    x, v, _, _ = drive(fallback_planner(RULES), road, 67.0, 4.0, others=[blocker], seconds=8.0)
    assert v < 0.05 and x + 2.25 < 80.0 - 2.25


def test_fallback_waits_at_the_stop_line_for_a_gap_over_the_whole_crossing():
    zone = ConflictZone(center=np.array([70.0, 0.0]), radius_m=3.0, ego_s_m=70.0, movement="S->N")
    road = straight_map(stop_s=66.0, zones=(zone,))
    crosser = (70.0, -40.0, np.pi / 2, 6.0)  # reaches the zone in ~6.7 s
    planner = fallback_planner(RULES)
    planner.reset()
    snap = scene(0.0, 60.0, 0.0, [crosser])
    plan = planner.plan(snap, road, cv_prediction(snap), GateDecision(fallback=True))
    assert plan.reason == "gap" and plan.planned_s_m[-1] + 2.25 <= 66.0
