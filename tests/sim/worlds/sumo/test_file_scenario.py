"""``network.type = "file"``: an existing .sumocfg with its own demand, built here by netconvert."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scenarios.spec import Ego, Episode, Network, NetworkType, Scenario
from sim.errors import SimError
from sim.types import MANEUVER_INDEX
from sim.worlds.sumo.netgen import PlainXml, convert_plain

ARMS = {"s": (100.0, -100.0), "e": (250.0, 50.0), "n": (100.0, 200.0), "w": (-50.0, 50.0)}


def _write_scenario(root: Path) -> Path:
    """A 4-arm priority junction ``J1`` at (100, 50) with a few flows; returns the .sumocfg."""
    nodes = ['  <node id="J1" x="100" y="50" type="priority"/>']
    nodes += [f'  <node id="{a}" x="{x}" y="{y}" type="priority"/>' for a, (x, y) in ARMS.items()]
    edges = []
    for arm in ARMS:
        edges.append(f'  <edge id="{arm}2j" from="{arm}" to="J1" numLanes="1" speed="13.9"/>')
        edges.append(f'  <edge id="j2{arm}" from="J1" to="{arm}" numLanes="1" speed="13.9"/>')
    xml = PlainXml(
        nodes="<nodes>\n" + "\n".join(nodes) + "\n</nodes>\n",
        edges="<edges>\n" + "\n".join(edges) + "\n</edges>\n",
        connections="<connections/>\n",
    )
    net = convert_plain(xml, root)
    routes = root / "demand.rou.xml"
    routes.write_text(
        "<routes>\n"
        '  <vType id="van" vClass="delivery" length="5.5"/>\n'
        '  <flow id="fw" type="van" from="w2j" to="j2e" begin="0" end="300" period="exp(0.2)"/>\n'
        '  <flow id="fs" from="s2j" to="j2w" begin="0" end="300" period="exp(0.2)"/>\n'
        '  <flow id="fn" from="n2j" to="j2w" begin="0" end="300" period="exp(0.2)"/>\n'
        "</routes>\n"
    )
    cfg = root / "small.sumocfg"
    cfg.write_text(
        "<configuration>\n"
        f'  <input><net-file value="{net.name}"/><route-files value="{routes.name}"/></input>\n'
        "</configuration>\n"
    )
    return cfg


def _scenario(cfg: Path, junction: str, ego: bool = True) -> Scenario:
    return Scenario(
        network=Network(type=NetworkType.FILE, sumocfg=cfg.name, junction_id=junction),
        ego=Ego(enabled=ego, approach="west", turn="straight", start_offset_m=40.0),
        episode=Episode(warmup_s=20.0, duration_s=5.0, radius_m=60.0),
        source=str(cfg.parent / "scenario.toml"),
    )


def test_file_scenario_runs_with_its_own_demand(make_world, tmp_path) -> None:
    cfg = _write_scenario(tmp_path)
    world = make_world(_scenario(cfg, "J1"))
    rm = world.road_map
    assert np.allclose(rm.junction_center, [100.0, 50.0])
    # ego.approach "west" = travelling east: edge w2j, straight to j2e
    assert rm.ego_route[0, 0] < 50.0 and rm.ego_route[-1, 0] > 150.0
    assert rm.stop_lines.shape == (4, 2, 2)
    snap = world.reset(0)
    seen_routes = set()
    while not world.done:
        snap = world.step(0.0)
        snap.validate()
        seen_routes |= set(snap.route_maneuver[snap.ego != np.arange(snap.num_agents)].tolist())
    assert snap.has_ego and snap.route_maneuver[snap.ego] == MANEUVER_INDEX["straight"]
    assert snap.num_agents > 1
    # flows w->e (straight), s->w (left), n->w (right)
    assert seen_routes & {MANEUVER_INDEX["left"], MANEUVER_INDEX["right"]}


def test_file_scenario_without_ego(make_world, tmp_path) -> None:
    cfg = _write_scenario(tmp_path)
    world = make_world(_scenario(cfg, "J1", ego=False))
    snap = world.reset(1)
    assert not snap.has_ego and world.road_map.ego_route.shape == (0, 2)


def test_unknown_junction_lists_the_ids(make_world, tmp_path) -> None:
    cfg = _write_scenario(tmp_path)
    with pytest.raises(SimError) as info:
        make_world(_scenario(cfg, "J9"))
    message = str(info.value)
    assert "'J9'" in message and "J1" in message and "e, n, s, w" in message


def test_missing_sumocfg_is_sim_error(make_world, tmp_path) -> None:
    with pytest.raises(SimError, match="not found"):
        make_world(_scenario(tmp_path / "absent.sumocfg", "J1"))


def test_sumo_error_mid_episode_is_sim_error_and_world_recovers(make_world, tmp_path) -> None:
    cfg = _write_scenario(tmp_path)
    # a vehicle with a broken route, read only when its departure comes near (route-steps 1)
    valid = "".join(
        f'  <vehicle id="ok{t}" depart="{t}"><route edges="w2j j2e"/></vehicle>\n'
        for t in (5, 10, 15, 20, 24)
    )
    (tmp_path / "demand.rou.xml").write_text(
        "<routes>\n" + valid + '  <vehicle id="bad" depart="26"><route edges="w2j nowhere"/>'
        "</vehicle>\n</routes>\n"
    )
    world = make_world(_scenario(cfg, "J1", ego=False), extra_args=["--route-steps", "1"])
    for _ in range(2):  # the failed episode does not poison the next reset
        snap = world.reset(0)
        with pytest.raises(SimError) as info:
            while not world.done:
                snap = world.step(0.0)
        assert 20.0 < snap.t_s < 26.0
        assert str(info.value).startswith("SUMO: ") and "'nowhere'" in str(info.value)
