"""A tiny SUMO network built from plain XML with netconvert, and its lane graph."""

from __future__ import annotations

import subprocess

import pytest

from predictors.pgp.lane_graph import build_lane_graph
from sim.worlds.sumo.netgen import netconvert_binary

NODES = """<nodes>
  <node id="W" x="-60" y="0" type="priority"/>
  <node id="C" x="0" y="0" type="priority"/>
  <node id="E" x="60" y="0" type="priority"/>
  <node id="N" x="0" y="60" type="priority"/>
</nodes>
"""
# W -> C two lanes plus a sidewalk (lane 0, pedestrians only), C -> E two lanes, C -> N one lane
EDGES = """<edges>
  <edge id="WC" from="W" to="C" numLanes="3" speed="13.9" sidewalkWidth="0">
    <lane index="0" allow="pedestrian" width="2"/>
  </edge>
  <edge id="CE" from="C" to="E" numLanes="2" speed="13.9"/>
  <edge id="CN" from="C" to="N" numLanes="1" speed="13.9"/>
</edges>
"""


@pytest.fixture(scope="session")
def tiny_net(tmp_path_factory):
    """Path of the tiny network's ``.net.xml``."""
    d = tmp_path_factory.mktemp("tinynet")
    (d / "n.nod.xml").write_text(NODES)
    (d / "e.edg.xml").write_text(EDGES)
    net = d / "tiny.net.xml"
    subprocess.run(
        [
            netconvert_binary(),
            "--node-files",
            str(d / "n.nod.xml"),
            "--edge-files",
            str(d / "e.edg.xml"),
            "--offset.disable-normalization",
            "--no-turnarounds",
            "-o",
            str(net),
        ],
        check=True,
        capture_output=True,
    )
    return net


@pytest.fixture(scope="session")
def tiny_graph(tiny_net):
    return build_lane_graph(tiny_net)
