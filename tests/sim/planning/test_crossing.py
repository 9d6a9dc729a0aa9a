"""Gap acceptance over the whole crossing: go / no-go against crossing traffic at known time
gaps, waiting road users, a vehicle standing in the junction, and keep-clear."""

from __future__ import annotations

import numpy as np
import pytest

from predictors.base import FRAME_DT_S, KINDS, TF
from sim.geometry.route import Route
from sim.planning.crossing import GapConfig, check_gap, go_times
from sim.planning.hypotheses import Hypotheses
from sim.planning.trajectories import extend
from sim.types import ConflictZone, Snapshot

CAR, PED = KINDS.index("car"), KINDS.index("pedestrian")
ROUTE = Route(np.array([[-30.0, 0.0], [60.0, 0.0]]))  # along +x; s = x + 30
ZONE = (ConflictZone(center=np.array([0.0, 0.0]), radius_m=3.0, ego_s_m=30.0, movement="S->N"),)
CFG = GapConfig(accel_mps2=1.5, speed_mps=8.0, buffer_s=1.0, margin_m=1.0)
EGO_S = 20.0  # the ego's centre 10 m before the zone centre, standing


def scene(agents: list[tuple[float, float, float, float, int]]) -> Snapshot:
    """The ego standing at x = -10 plus agents ``(x, y, heading, speed, kind)``."""
    rows = [(-10.0, 0.0, 0.0, 0.0, CAR), *agents]
    a = np.array([r[:4] for r in rows], float)
    n = len(rows)
    return Snapshot(
        t_s=0.0,
        ids=np.arange(n, dtype=np.int64),
        kind=np.array([r[4] for r in rows], np.int64),
        xy=a[:, :2],
        heading=a[:, 2],
        speed=a[:, 3],
        accel=np.zeros(n),
        size=np.tile([4.5, 1.8], (n, 1)),
        ego=0,
    )


def hypotheses(trajs: list[np.ndarray], ids: list[int], heading: float = np.pi / 2) -> Hypotheses:
    """Hypotheses of agents heading north (across the ego's route) by default."""
    xy = np.stack(trajs)  # (H, TF + 1, 2)
    h = xy.shape[0]
    return Hypotheses(
        xy=xy,
        heading=np.full(xy.shape[:2], heading),
        size=np.tile([4.5, 1.8], (h, 1)),
        margin=np.zeros(xy.shape[:2]),
        agent_id=np.array(ids, np.int64),
        in_lane=np.zeros(h, bool),
        primary=np.ones(h, bool),
        trailing=np.zeros(h, bool),
    )


def crossing_car(arrival_s: float, speed: float = 10.0) -> np.ndarray:
    """A car driving north through the zone centre, there at ``arrival_s``."""
    t = np.arange(TF + 1) * FRAME_DT_S
    return np.stack([np.zeros_like(t), speed * (t - arrival_s)], axis=-1)


def test_go_times_follow_the_ramp_then_the_cap():
    t = go_times(0.0, 0.0, np.array([3.0, 100.0]), accel_mps2=1.5, speed_mps=6.0)
    assert t[0] == pytest.approx(np.sqrt(2 * 3.0 / 1.5))
    assert t[1] == pytest.approx(4.0 + (100.0 - 12.0) / 6.0)  # 4 s ramp over 12 m
    assert go_times(5.0, 3.0, np.array([2.0]), 1.0, 5.0)[0] == 0.0


def test_extend_holds_the_last_velocity():
    out = extend(crossing_car(0.0)[None], horizon_s=5.0)
    assert out.shape == (1, 11, 2)
    assert np.allclose(out[0, :, 1], 10.0 * np.arange(11) * FRAME_DT_S)  # steady: as it was


@pytest.mark.parametrize(
    ("arrival_s", "clear"),
    [
        (3.5, False),  # arrives while the ego crosses (window 1.5 ... 5.5 s)
        (5.6, False),  # beyond the 3 s prediction, inside the window: the extension counts
        (8.0, True),  # well after the ego has left
        (-1.0, True),  # already through
    ],
)
def test_go_no_go_against_crossing_traffic(arrival_s: float, clear: bool):
    obs = scene([(0.0, -10.0 * arrival_s, np.pi / 2, 10.0, CAR)])
    out = check_gap(obs, ROUTE, ZONE, hypotheses([crossing_car(arrival_s)], [1]), EGO_S, CFG)
    assert out.clear is clear
    if not clear:
        assert out.reason == "gap" and out.agent_id == 1 and out.zone == "S->N"


def test_waiting_road_users_do_not_block_but_one_standing_in_the_zone_does():
    kerb = np.repeat([[0.0, -8.0]], TF + 1, axis=0)  # a pedestrian waiting at the kerb
    obs = scene([(0.0, -8.0, np.pi / 2, 0.0, PED)])
    assert check_gap(obs, ROUTE, ZONE, hypotheses([kerb], [1]), EGO_S, CFG).clear
    stuck = np.repeat([[0.5, 1.0]], TF + 1, axis=0)  # a car standing inside the zone
    obs = scene([(0.5, 1.0, np.pi / 2, 0.0, CAR)])
    out = check_gap(obs, ROUTE, ZONE, hypotheses([stuck], [1]), EGO_S, CFG)
    assert not out.clear and out.agent_id == 1


def test_keep_clear_needs_room_past_the_exit():
    # the ego's centre once its rear has left the zone: s = 35.25, front 37.5, + 2 m gap
    near = scene([(10.0, 0.0, 0.0, 0.0, CAR)])  # rear at s = 37.75 < 39.5
    out = check_gap(near, ROUTE, ZONE, _none(), EGO_S, CFG)
    assert not out.clear and out.reason == "keep_clear" and out.agent_id == 1
    far = scene([(15.0, 0.0, 0.0, 0.0, CAR)])  # rear at s = 42.75
    assert check_gap(far, ROUTE, ZONE, _none(), EGO_S, CFG).clear
    moving = scene([(10.0, 0.0, 0.0, 8.0, CAR)])  # driving off: no need to wait
    assert check_gap(moving, ROUTE, ZONE, _none(), EGO_S, CFG).clear


def _none() -> Hypotheses:
    e = np.zeros((0, TF + 1))
    return Hypotheses(np.zeros((0, TF + 1, 2)), e, np.zeros((0, 2)), e, np.zeros(0, np.int64))


def test_a_pedestrian_walking_along_the_sidewalk_does_not_block():
    t = np.arange(TF + 1) * FRAME_DT_S
    walk = np.stack([-3.0 + 1.4 * t, np.full_like(t, 5.0)], axis=-1)  # beside the zone
    obs = scene([(-3.0, 5.0, 0.0, 1.4, PED)])
    ped = hypotheses([walk], [1], heading=0.0)
    ped = Hypotheses(ped.xy, ped.heading, np.array([[0.5, 0.5]]), ped.margin, ped.agent_id)
    assert check_gap(obs, ROUTE, ZONE, ped, EGO_S, CFG).clear


def test_extension_lets_a_braking_agent_stop_and_keeps_a_steady_one_going():
    t = np.arange(TF + 1) * FRAME_DT_S
    # braking at 2 m/s^2 from 7 m/s: 3.5 s to stop, 12.25 m; at 3 s it still moves at 1 m/s
    braking = np.stack([7.0 * t - t**2, np.zeros_like(t)], axis=-1)
    out = extend(braking[None], horizon_s=8.0)
    assert out[0, -1, 0] == pytest.approx(12.25, abs=0.15)
    steady = np.stack([5.0 * t, np.zeros_like(t)], axis=-1)
    assert extend(steady[None], horizon_s=8.0)[0, -1, 0] == pytest.approx(40.0)


def test_an_agent_going_the_ego_way_through_a_zone_is_not_crossing_traffic():
    """A right-turner from the opposite arm already heading along the ego's exit, ahead of
    it in the zone while the ego would cross: a leader (the agent check's), not a gap to wait
    for; the same footprints heading across the route block."""
    t = np.arange(TF + 1) * FRAME_DT_S
    ahead = np.stack([-3.0 + 3.0 * t, np.full_like(t, 0.3)], axis=-1)  # in the zone, eastwards
    obs = scene([(-3.0, 0.3, 0.0, 3.0, CAR)])
    assert check_gap(obs, ROUTE, ZONE, hypotheses([ahead], [1], heading=0.0), EGO_S, CFG).clear
    out = check_gap(obs, ROUTE, ZONE, hypotheses([ahead], [1], heading=np.pi / 2), EGO_S, CFG)
    assert not out.clear and out.agent_id == 1


def test_only_main_hypotheses_are_gap_checked():
    """A fallback's alternative hypothesis (another member or maneuver) does not block the gap
    over the whole crossing (it acts within the plan's horizon, through the yielding rule and
    the agent check); the same trajectory as the agent's main hypothesis does."""
    main = hypotheses([crossing_car(2.5)], [1])
    alt = Hypotheses(
        main.xy,
        main.heading,
        main.size,
        main.margin,
        main.agent_id,
        main.in_lane,
        np.zeros(1, bool),
        main.trailing,
    )
    obs = scene([(0.0, -25.0, np.pi / 2, 10.0, CAR)])
    assert not check_gap(obs, ROUTE, ZONE, main, EGO_S, CFG).clear
    assert check_gap(obs, ROUTE, ZONE, alt, EGO_S, CFG).clear
