"""``predguard scenario inspect`` and ``scenario from-osm`` (on a hand-written OSM extract of a
signalized city junction with painted bicycle lanes and a 20 m pre-junction segment)."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

import pytest

from scenarios.loader import load_scenario
from sim.cli.app import main
from tests.sim.worlds.sumo.citynet import build

OSM = Path(__file__).parent / "data" / "city_junction.osm"


@pytest.fixture(scope="module")
def osm_scenario(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("osm")
    elsewhere = tmp_path_factory.mktemp("cwd")
    old = os.getcwd()
    os.chdir(elsewhere)  # randomTrips writes helper files where it runs: not here
    try:
        assert main(["scenario", "from-osm", str(OSM), "--out", str(out)]) == 0
    finally:
        os.chdir(old)
    assert not list(elsewhere.iterdir())
    return out / "scenario.toml"


def test_from_osm_builds_a_ready_scenario(osm_scenario: Path, make_world) -> None:
    out = osm_scenario.parent
    for kind in ("car", "bicycle", "pedestrian"):
        text = (out / f"{kind}.rou.xml").read_text()
        assert text.count("<vehicle" if kind != "pedestrian" else "<person") > 50, kind
    net = (out / "net.net.xml").read_text()
    assert 'type="traffic_light"' in net and 'function="crossing"' in net
    assert 'allow="bicycle"' in net  # cycleway=lane became a bicycle-only lane
    scenario = load_scenario(osm_scenario)
    tree = tomllib.loads(osm_scenario.read_text())
    assert tree["ego"] == {"approach": "south", "turn": "left", "target_speed_mps": 10.0}
    world = make_world(scenario)
    snap = world.reset(0)
    kinds = set()
    for _ in range(50):
        snap = world.step(None)
        kinds |= set(snap.kind.tolist())
    assert snap.has_ego and len(kinds) >= 2
    # the 20 m segment before the stop line: the ego's route starts on the edge before it
    assert len(world.ego_plan.edges) >= 3


def test_inspect_lists_junctions_lanes_and_programs(city_cfg: Path, capsys) -> None:
    assert main(["scenario", "inspect", str(city_cfg)]) == 0
    text = capsys.readouterr().out
    assert "1 junctions with car movements, 1 signalized" in text
    assert "junction J (traffic_light" in text
    assert "signal J: programs 0 (cycle 90 s, longest phase 42 s)" in text
    assert "west   w_in: 3 lanes (0 bicycle only, 1 car bicycle, 2 car bicycle)" in text
    assert "uturn    -> j_w from lane 2" in text
    assert "ego (passenger car): south: straight, left, right, uturn;" in text


def test_inspect_writes_a_toml_that_runs(city_cfg: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "scen" / "j.toml"
    assert main(["scenario", "inspect", str(city_cfg), "--junction", "J", "--write", str(out)]) == 0
    scenario = load_scenario(out)
    assert scenario.network.junction_id == "J" and scenario.ego.turn.value == "left"
    assert main(["scenario", "inspect", str(city_cfg), "--junction", "nope"]) == 2
    assert "junction 'nope' has no car movement here; junctions: J" in capsys.readouterr().err
    net = city_cfg.parent / "city.net.xml"
    assert main(["scenario", "inspect", str(net), "--write", str(out)]) == 2


def test_show_says_which_axes_act(osm_scenario: Path, capsys, tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    text = osm_scenario.read_text().replace(
        'sumocfg = "scenario.sumocfg"', f'sumocfg = "{osm_scenario.parent / "scenario.sumocfg"}"'
    )
    shift = "[shift.behavior]\nbehavior.sigma = 0.8\n[shift.demand]\nnetwork.demand_scale = 2.0\n"
    path.write_text(text + "\n" + shift)
    assert main(["scenario", "show", str(path)]) == 0
    out = capsys.readouterr().out
    assert "behavior    acts on the scenario's own vTypes" in out
    assert "demand      acts on its flows and trips" in out
    assert "geometry    no targets" in out


@pytest.fixture(scope="module")
def city_cfg(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build(tmp_path_factory.mktemp("city_inspect"))
