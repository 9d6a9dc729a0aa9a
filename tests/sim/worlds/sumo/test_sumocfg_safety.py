"""A hostile ``.sumocfg`` (outputs to absolute paths, ``../``, detectors, device params) writes
nothing outside the run's own temporary folder (issue 14, item 8)."""

from __future__ import annotations

from pathlib import Path

import pytest

from scenarios.spec import Ego, Episode, Network, NetworkType, Scenario
from sim.errors import SimError
from sim.worlds.sumo.sumocfg import keeps_option, option_table, prepare_inputs
from tests.sim.worlds.sumo.citynet import DEMAND, build


def _hostile(root: Path, outside: Path) -> Path:
    routes = DEMAND.replace(
        '<vType id="bike" vClass="bicycle"/>',
        '<vType id="bike" vClass="bicycle">'
        f'<param key="device.ssm.file" value="{outside}/ssm_param.xml"/>'
        '<param key="has.ssm.device" value="true"/>'
        f'<param key="device.fcd.file" value="{outside}/fcd_param.xml"/></vType>',
    )
    cfg = build(root / "scenario", routes=routes)
    (cfg.parent / "det.add.xml").write_text(
        "<additional>\n"
        f'  <e1Detector id="d1" lane="w_in_1" pos="10" period="1" file="{outside}/det.xml"/>\n'
        '  <edgeData id="ed" period="1" file="../edgedata.xml"/>\n'
        "</additional>\n"
    )
    cfg.write_text(
        "<configuration>\n"
        "  <input>\n"
        '    <net-file value="city.net.xml"/>\n'
        '    <route-files value="demand.rou.xml"/>\n'
        '    <additional-files value="det.add.xml"/>\n'
        "  </input>\n"
        "  <output>\n"
        f'    <tripinfo-output value="{outside}/tripinfo.xml"/>\n'
        '    <summary-output value="../summary.xml"/>\n'
        f'    <fcd-output value="{outside}/fcd.xml"/>\n'
        "  </output>\n"
        '  <time><begin value="0"/></time>\n'
        f'  <report><log value="{outside}/log.txt"/><error-log value="../err.txt"/></report>\n'
        '  <ssm_device><device.ssm.probability value="1"/>'
        f'<device.ssm.file value="{outside}/ssm.xml"/></ssm_device>\n'
        f'  <save-state.times value="3"/><save-state.files value="{outside}/state.xml"/>\n'
        "</configuration>\n"
    )
    return cfg


def test_option_table_knows_sumo_options() -> None:
    table = option_table()
    assert table["tripinfo"][0] == "tripinfo-output"  # a synonym
    assert not keeps_option(*table["tripinfo-output"])
    assert not keeps_option(*table["device.ssm.file"])
    assert not keeps_option(*table["output-prefix"])
    assert keeps_option(*table["net-file"]) and keeps_option(*table["begin"])
    assert keeps_option(*table["time-to-teleport"])


def test_hostile_sumocfg_writes_only_into_the_run_folder(make_world, tmp_path: Path) -> None:
    outside = tmp_path / "outside"
    outside.mkdir()
    cfg = _hostile(tmp_path, outside)
    before = {p for p in tmp_path.rglob("*")}
    scenario = Scenario(
        network=Network(type=NetworkType.FILE, sumocfg=str(cfg), junction_id="J"),
        ego=Ego(approach="west", turn="straight", start_offset_m=40.0),
        episode=Episode(warmup_s=2.0, duration_s=60.0, radius_m=60.0),
    )
    world = make_world(scenario, ssm_output=tmp_path / "ours" / "ssm.xml")
    dropped = set(world.file_inputs.dropped)
    assert {"tripinfo-output", "summary-output", "log", "device.ssm.file"} <= dropped
    world.reset(0)
    for _ in range(60):
        world.step(None)
    world.close()
    after = {p for p in tmp_path.rglob("*")}
    # only our own SSM output appeared; nothing the hostile config asked for
    assert after - before == {tmp_path / "ours", tmp_path / "ours" / "ssm.xml"}
    assert not list(outside.iterdir())
    assert not (tmp_path / "scenario").joinpath("..", "summary.xml").resolve().exists()


def test_unknown_option_is_refused(tmp_path: Path) -> None:
    cfg = build(tmp_path)
    cfg.write_text(
        '<configuration><net-file value="city.net.xml"/><no-such-option value="1"/></configuration>'
    )
    with pytest.raises(SimError, match="no option 'no-such-option'"):
        prepare_inputs(cfg, tmp_path / "run")
