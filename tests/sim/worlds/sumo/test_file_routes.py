"""Ego routes on a constructed city junction (``citynet``): every movement that exists starts with
the default offset; bicycle lanes, short multi-edge approaches, several lanes per movement and
U-turns are handled; a movement that does not exist is refused with the list."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scenarios.spec import Ego, Episode, Network, NetworkType, Scenario
from sim.errors import SimError
from sim.worlds.sumo.egoplan import available, plan_ego
from sim.worlds.sumo.topology import JunctionTopology, read_net
from tests.sim.worlds.sumo.citynet import build


@pytest.fixture(scope="module")
def city(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build(tmp_path_factory.mktemp("city"))


@pytest.fixture(scope="module")
def topo(city: Path) -> JunctionTopology:
    return JunctionTopology.of(read_net(str(city.parent / "city.net.xml")), "J", geometric=True)


def _scenario(cfg: Path, approach: str, turn: str, **ego) -> Scenario:
    return Scenario(
        network=Network(type=NetworkType.FILE, sumocfg=str(cfg), junction_id="J"),
        ego=Ego(approach=approach, turn=turn, **ego),
        episode=Episode(warmup_s=2.0, duration_s=60.0, radius_m=80.0),
    )


def test_movements_keep_uturns_apart_and_skip_bicycle_lanes(topo: JunctionTopology) -> None:
    have = available(topo)
    assert have == {a: ["straight", "left", "right", "uturn"] for a in have}
    assert set(have) == {"south", "east", "north", "west"}
    uturns = [m for m in topo.movements if m.maneuver == "uturn"]
    assert uturns and all(m.direction == "t" and m.angle_deg > 150 for m in uturns)
    # the U-turn is labelled left for the predictors' classes, but never picked as "left"
    plan = plan_ego(topo, "east", "left", 40.0, True)
    assert plan.movement.out_edge == "j_s" and plan.movement.maneuver == "left"


def test_several_lanes_per_movement_bicycle_lane_never_used(topo: JunctionTopology) -> None:
    straight = plan_ego(topo, "west", "straight", 40.0, True)
    # w_in_0 is bicycle-only: the rightmost car lane is index 1
    assert straight.start_lane == "w_in_1"
    left = plan_ego(topo, "west", "left", 40.0, True)
    assert left.start_lane == "w_in_2"
    for plan in (straight, left):
        assert all(topo.net.getLane(lid).allows("passenger") for lid in plan.lane_path)


def test_short_approach_extends_over_upstream_edges(topo: JunctionTopology) -> None:
    plan = plan_ego(topo, "south", "straight", 80.0, True)  # s_near is only 20 m long
    assert plan.edges[:2] == ("s_far", "s_near")
    assert plan.start_lane.startswith("s_far_")
    assert plan.stop_s_m - 80.0 == pytest.approx(
        plan.depart_pos_m
        * _drawn(topo, plan.start_lane)
        / topo.net.getLane(plan.start_lane).getLength(),
        abs=0.05,
    )
    with pytest.raises(SimError, match=r"only .* m of passenger road .* <= "):
        plan_ego(topo, "south", "straight", 400.0, True)
    fallback = plan_ego(topo, "south", "straight", 400.0, False)  # the default falls back
    assert 10.0 <= fallback.start_offset_m < 120.0


def _distance_to_polyline(p: np.ndarray, poly: np.ndarray) -> float:
    a, b = poly[:-1], poly[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum((ab**2).sum(1), 1e-12), 0, 1)
    return float(np.linalg.norm(a + t[:, None] * ab - p, axis=1).min())


def _drawn(topo: JunctionTopology, lane_id: str) -> float:
    shape = np.asarray(topo.net.getLane(lane_id).getShape())[:, :2]
    return float(np.linalg.norm(np.diff(shape, axis=0), axis=1).sum())


def test_missing_movement_lists_what_exists(city: Path, tmp_path: Path) -> None:
    # a tee: drop the east arm's incoming edge
    text = (city.parent / "city.net.xml").read_text()
    assert 'id="e_in"' in text
    import subprocess

    from tests.sim.worlds.sumo.citynet import EDGES, NETCONVERT, NODES

    (tmp_path / "t.nod.xml").write_text(NODES)
    edges = "\n".join(ln for ln in EDGES.splitlines() if 'id="e_in"' not in ln)
    (tmp_path / "t.edg.xml").write_text(edges.format(north_length="150"))
    net = tmp_path / "t.net.xml"
    subprocess.run(
        [
            NETCONVERT,
            "-n",
            str(tmp_path / "t.nod.xml"),
            "-e",
            str(tmp_path / "t.edg.xml"),
            "-o",
            str(net),
        ],
        capture_output=True,
        check=True,
    )
    topo = JunctionTopology.of(read_net(str(net)), "J", geometric=True)
    with pytest.raises(SimError) as info:
        plan_ego(topo, "east", "straight", 40.0, False)
    message = str(info.value)
    assert "from approach 'east'" in message and "east:" not in message.split("exist:")[1]
    assert "south: straight, left, right, uturn" in message


def test_every_movement_runs_with_the_default_offset(make_world, city: Path, topo) -> None:
    """The Goal of issue 15 on this junction: each approach x turn that exists starts the ego
    (the default offset, 80 m, is longer than three of the approaches' first edge)."""
    ran = 0
    for approach, turns in available(topo).items():
        for turn in turns:
            world = make_world(_scenario(city, approach, turn))
            snap = world.reset(0)
            for _ in range(20):
                snap = world.step(None)
            assert snap.has_ego, (approach, turn)
            route = world.road_map.ego_route
            # the ego drives on its route (the footprint centre is on the lane's centre line)
            gap = _distance_to_polyline(snap.xy[snap.ego], route)
            assert gap < 3.0, (approach, turn, gap)
            world.close()
            ran += 1
    assert ran == 16


def test_route_ends_inside_the_radius(topo: JunctionTopology) -> None:
    """Near the edge of the observed region the ego would close in on road users it cannot
    see: it leaves the simulation its stopping distance inside the radius."""
    plan = plan_ego(topo, "west", "straight", 40.0, True, radius_m=80.0)
    exit_lane = topo.net.getLane(plan.lane_path[-1])
    assert plan.edges[-1] == exit_lane.getEdge().getID() == "j_e"
    shape = np.asarray(exit_lane.getShape())[:, :2]
    factor = _drawn(topo, exit_lane.getID()) / exit_lane.getLength()
    s = plan.arrival_pos_m * factor
    seg = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(shape, axis=0), axis=1))])
    point = np.array([np.interp(s, seg, shape[:, 0]), np.interp(s, seg, shape[:, 1])])
    assert np.linalg.norm(point - topo.centre) == pytest.approx(60.0, abs=0.5)
    small = plan_ego(topo, "west", "straight", 40.0, True, radius_m=20.0)  # no less than
    assert small.arrival_pos_m >= 9.5  # 10 m past the junction's exit


def test_the_ego_leaves_at_its_exit(make_world, city: Path) -> None:
    world = make_world(_scenario(city, "east", "straight", start_offset_m=30.0))
    snap = world.reset(0)
    last = None
    for _ in range(300):
        if snap.has_ego:
            last = snap.xy[snap.ego].copy()
        elif last is not None:
            break
        snap = world.step(None)
    assert last is not None and not snap.has_ego
    # radius 80 m: gone 20 m inside it (its footprint centre is half a car behind its front)
    assert np.linalg.norm(last - world.road_map.junction_center) == pytest.approx(57.75, abs=1.5)
