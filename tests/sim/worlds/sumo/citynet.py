"""A constructed city junction for the ``file``-network tests, built by netconvert from plain XML.

Modelled on a measured urban junction: signalized ``J`` at the origin; the south approach is
two edges (``s_far`` 100 m, then a 20 m ``s_near`` that widens to a bicycle lane plus two car
lanes, as short pre-junction segments do); the west approach has a bicycle-only lane beside
its car lanes; the north approach's lanes declare 10 % more length than they are drawn
(``length`` attribute); east, north and west are 2-lane, 150 m arms. netconvert guesses the
connections and adds turnarounds (U-turns) on the leftmost lanes. An additional file holds a
second program ``interactive`` with hour-long phases.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

NETCONVERT = str(Path(sys.executable).parent / "netconvert")

NODES = """<nodes>
  <node id="J" x="0" y="0" type="traffic_light"/>
  <node id="S2" x="0" y="-120"/>
  <node id="S1" x="0" y="-20"/>
  <node id="E" x="150" y="0"/>
  <node id="N" x="0" y="150"/>
  <node id="W" x="-150" y="0"/>
</nodes>
"""

EDGES = """<edges>
  <edge id="s_far" from="S2" to="S1" numLanes="2" speed="13.9"/>
  <edge id="s_near" from="S1" to="J" numLanes="3" speed="13.9">
    <lane index="0" allow="bicycle" width="1.8"/>
  </edge>
  <edge id="j_s" from="J" to="S2" numLanes="2" speed="13.9"/>
  <edge id="e_in" from="E" to="J" numLanes="2" speed="13.9"/>
  <edge id="j_e" from="J" to="E" numLanes="2" speed="13.9"/>
  <edge id="n_in" from="N" to="J" numLanes="2" speed="13.9" length="{north_length}"/>
  <edge id="j_n" from="J" to="N" numLanes="2" speed="13.9"/>
  <edge id="w_in" from="W" to="J" numLanes="3" speed="13.9">
    <lane index="0" allow="bicycle" width="1.8"/>
  </edge>
  <edge id="j_w" from="J" to="W" numLanes="3" speed="13.9">
    <lane index="0" allow="bicycle" width="1.8"/>
  </edge>
</edges>
"""

INTERACTIVE = """<additional>
  <tlLogic id="J" type="static" programID="interactive" offset="0">
    <phase duration="3600" state="{red}"/>
    <phase duration="3600" state="{green}"/>
  </tlLogic>
</additional>
"""


def build(root: Path, north_factor: float = 1.1, routes: str | None = None) -> Path:
    """Write the net, demand and config into ``root``; returns the ``.sumocfg``."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "city.nod.xml").write_text(NODES)
    drawn_north = 150.0  # N to J; netconvert trims it at the junction, the declared one stays
    (root / "city.edg.xml").write_text(EDGES.format(north_length=f"{drawn_north * north_factor}"))
    net = root / "city.net.xml"
    proc = subprocess.run(
        [
            NETCONVERT,
            "-n",
            str(root / "city.nod.xml"),
            "-e",
            str(root / "city.edg.xml"),
            "-o",
            str(net),
            "--no-warnings",
            "true",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    links = _link_count(net)
    (root / "programs.add.xml").write_text(INTERACTIVE.format(red="r" * links, green="G" * links))
    (root / "demand.rou.xml").write_text(routes if routes is not None else DEMAND)
    cfg = root / "city.sumocfg"
    cfg.write_text(
        "<configuration>\n  <input>\n"
        '    <net-file value="city.net.xml"/>\n'
        '    <route-files value="demand.rou.xml"/>\n'
        "  </input>\n</configuration>\n"
    )
    return cfg


DEMAND = """<routes>
  <vType id="car" vClass="passenger" accel="2.0" sigma="0.4"/>
  <vType id="bike" vClass="bicycle"/>
  <flow id="we" type="car" from="w_in" to="j_e" begin="0" end="600" period="exp(0.15)"/>
  <flow id="ew" type="car" from="e_in" to="j_w" begin="0" end="600" period="exp(0.15)"/>
  <flow id="ns" type="car" from="n_in" to="j_s" begin="0" end="600" period="exp(0.1)"/>
  <flow id="sn" type="car" from="s_far" to="j_n" begin="0" end="600" period="exp(0.1)"/>
  <flow id="wb" type="bike" from="w_in" to="j_e" begin="0" end="600" period="exp(0.15)"/>
</routes>
"""


def _link_count(net: Path) -> int:
    import xml.etree.ElementTree as ET

    root = ET.parse(net).getroot()
    logic = root.find("tlLogic")
    assert logic is not None
    return len(logic.find("phase").get("state"))
