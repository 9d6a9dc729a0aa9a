"""``network_file``: the net a data set's scenario names, for PGP's lane graph."""

from __future__ import annotations

from pathlib import Path

import pytest

from predictors.base import PredictorError
from sim.cli.commands.train import network_file
from sim.errors import SimError
from tests.sim.worlds.sumo import citynet


def _manifest(cfg: Path) -> dict:
    network = {"type": "file", "sumocfg": str(cfg), "junction_id": "J"}
    return {"backend": "sumo", "scenario": {"network": network}}


def test_a_file_network_gives_the_net_its_sumocfg_names(tmp_path: Path) -> None:
    cfg = citynet.build(tmp_path / "city")
    net = network_file(_manifest(cfg))
    assert net == (tmp_path / "city" / "city.net.xml").resolve()
    assert net.is_file()  # the net itself is not a temporary copy


def test_a_sumocfg_without_a_net_is_refused(tmp_path: Path) -> None:
    cfg = tmp_path / "bare.sumocfg"
    cfg.write_text("<configuration><input></input></configuration>\n")
    with pytest.raises(SimError, match="names no <input><net-file>"):
        network_file(_manifest(cfg))


def test_a_highway_data_set_is_refused() -> None:
    with pytest.raises(PredictorError, match="needs a data set collected on a SUMO scenario"):
        network_file({"backend": "highway", "scenario": {}})
