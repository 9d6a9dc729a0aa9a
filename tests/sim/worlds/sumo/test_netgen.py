"""Network generation: plain XML, netconvert, cache, signal programs, netconvert failures."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from scenarios.spec import Network, NetworkType, Signals
from sim.errors import SimError
from sim.worlds.sumo.netgen import PlainXml, build_network, convert_plain, network_hash, plain_xml
from sim.worlds.sumo.signals import link_table, phases
from sim.worlds.sumo.topology import JunctionTopology, read_net


def test_cross_and_tee_have_their_arms() -> None:
    cross = plain_xml(Network(type=NetworkType.CROSS))
    tee = plain_xml(Network(type=NetworkType.TEE))
    assert cross.edges.count("<edge ") == 8
    assert tee.edges.count("<edge ") == 6
    assert "N_in" not in tee.edges
    assert cross.connections.count("<crossing ") == 4
    assert plain_xml(Network(crossings=False)).connections.count("<crossing ") == 0


def test_build_is_cached_by_network_hash() -> None:
    net = Network(lanes=1, approach_length_m=60.0)
    first = build_network(net)
    mtime = first.stat().st_mtime_ns
    again = build_network(Network(lanes=1, approach_length_m=60.0))
    assert again == first and again.stat().st_mtime_ns == mtime
    assert network_hash(net) in str(first)
    assert network_hash(Network(lanes=2, approach_length_m=60.0)) != network_hash(net)


def test_skew_rotates_east_west_arms() -> None:
    topo = JunctionTopology.of(read_net(str(build_network(Network(skew_deg=30.0)))), "C")
    east = topo.net.getNode("E").getCoord()
    assert east[1] == pytest.approx(east[0] * 0.57735, rel=1e-2)  # tan(30 deg)
    # the south approach still turns left into the west arm
    assert topo.out_edge_for("S_in", "left") == "W_out"
    assert topo.out_edge_for("S_in", "right") == "E_out"


def test_lanes_per_approach() -> None:
    topo = JunctionTopology.of(read_net(str(build_network(Network(lanes=3)))), "C")
    lanes = topo.net.getEdge("S_in").getLanes()
    assert len(lanes) == 4  # sidewalk + 3
    assert lanes[0].allows("pedestrian") and not lanes[0].allows("passenger")


def _tls_phases(net_file) -> list[tuple[float, str]]:
    root = ET.parse(net_file).getroot()
    return [(float(p.get("duration")), p.get("state")) for p in root.iter("phase")]


@pytest.mark.parametrize("left", ["permissive", "protected"])
def test_signal_program_follows_spec(left: str) -> None:
    signals = Signals(cycle_s=70.0, green_split=0.6, yellow_s=3.0, left=left, left_phase_s=8.0)
    net_file = build_network(Network(lanes=2, signals=signals))
    program = _tls_phases(net_file)
    assert sum(d for d, _ in program) == pytest.approx(70.0, abs=0.05)
    count, table = link_table(net_file)
    assert all(len(state) == count for _, state in program)
    assert program == [(round(d, 2), s) for d, s in phases(signals, table, count)]
    lefts = [i for i, (role, arm) in table.items() if role == "left" and arm == "S"]
    straights = [i for i, (role, arm) in table.items() if role == "straight" and arm == "S"]
    green_phases = [s for _, s in program if "G" in s]
    if left == "protected":
        assert len(program) == 8
        # the south left turn is green (G) in exactly one phase, in which south through is red
        left_green = [s for s in green_phases if all(s[i] == "G" for i in lefts)]
        assert len(left_green) == 1 and all(left_green[0][i] == "r" for i in straights)
    else:
        assert len(program) == 4
        a_green = [s for s in green_phases if all(s[i] == "G" for i in straights)]
        assert len(a_green) == 1 and all(a_green[0][i] == "g" for i in lefts)
        # split: the south-north green is 0.6 of the green time
        assert program[0][0] == pytest.approx(0.6 * (70.0 - 6.0), abs=0.01)


def test_protected_left_of_an_unopposed_stem_also_goes_with_its_through_phase() -> None:
    """A tee's stem (south) has no opposing approach: its left turns are G in their own phase
    and g (yielding to pedestrians) in the stem's through phase with its right turns, so a
    left turner at the head of the one shared lane does not hold the rights behind it. The
    east arm's left, opposed by the west's through traffic, stays red in its through phase."""
    signals = Signals(cycle_s=75.0, green_split=0.45, left="protected", left_phase_s=10.0)
    net_file = build_network(Network(type=NetworkType.TEE, lanes=1, signals=signals))
    program = _tls_phases(net_file)
    _, table = link_table(net_file)
    links = {(role, arm): i for i, (role, arm) in table.items() if role != "crossing"}
    stem_left, stem_right = links[("left", "S")], links[("right", "S")]
    east_left, east_through = links[("left", "E")], links[("straight", "E")]
    stem_left_only = [s for _, s in program if s[stem_left] == "G"]
    assert len(stem_left_only) == 1 and stem_left_only[0][stem_right] == "r"
    stem_through = [s for _, s in program if s[stem_right] == "g"]
    assert len(stem_through) == 1 and stem_through[0][stem_left] == "g"
    east_through_green = [s for _, s in program if s[east_through] == "G"]
    assert len(east_through_green) == 1 and east_through_green[0][east_left] == "r"
    # one go per cycle for the stem's left: G through what was its left yellow (one phase of
    # 10 + 3 s), then g, one amber, red
    seq = "".join(state[stem_left] for _, state in program)
    assert seq.strip("r") == "Ggy" and seq.count("y") == 1
    assert stem_left_only == [program[0][1]] and program[0][0] == pytest.approx(13.0)
    assert sum(d for d, _ in program) == pytest.approx(75.0, abs=0.05)
    count, _ = link_table(net_file)
    assert program == [(round(d, 2), s) for d, s in phases(signals, table, count)]


def test_tee_without_signals_is_priority() -> None:
    net_file = build_network(Network(type=NetworkType.TEE, signals=Signals(enabled=False)))
    assert _tls_phases(net_file) == []
    assert read_net(str(net_file)).getNode("C").getType() == "priority"


def test_netconvert_failure_is_one_line_with_its_message(tmp_path) -> None:
    broken = PlainXml(
        nodes='<nodes>\n  <node id="A" x="0" y="0"/>\n</nodes>\n',
        edges='<edges>\n  <edge id="AB" from="A" to="B" numLanes="1"/>\n</edges>\n',
        connections="<connections/>\n",
    )
    with pytest.raises(SimError) as info:
        convert_plain(broken, tmp_path)
    message = str(info.value)
    assert message.startswith("netconvert failed: ")
    assert "'B'" in message and "\n" not in message
