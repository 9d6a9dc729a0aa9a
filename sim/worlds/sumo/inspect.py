"""``predguard scenario inspect``: what a SUMO network offers the ego, junction by junction.

For a ``.sumocfg`` (its net and additional files) or a bare ``.net.xml``: every junction (three
or more neighbouring nodes) with at least one movement a passenger car can drive, signalized
ones first, then by the number of
car movements; per junction its approaches (compass, as :mod:`sim.worlds.sumo.egoplan` resolves
``ego.approach``), each approach's incoming edge with its lanes and the vehicle classes they
allow, the movements (maneuver -> outgoing edge, from which lanes), the ego's available
maneuvers, and the junction's signal programs with their cycle lengths (the active one last).
:func:`scenario_toml` writes a ready-to-run scenario for one junction.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from sim.errors import SimError
from sim.worlds.sumo.egoplan import approach_of_edge, available, car_movements
from sim.worlds.sumo.programs import Program, read_programs
from sim.worlds.sumo.sumocfg import option_table
from sim.worlds.sumo.topology import JunctionTopology, read_net

MANEUVER_ORDER = ("straight", "left", "right", "uturn")
MAIN_CLASSES = ("passenger", "bicycle", "pedestrian", "bus", "truck", "tram", "taxi")


@dataclass
class JunctionReport:
    """One junction as :func:`inspect_network` sees it."""

    junction_id: str
    kind: str
    xy: tuple[float, float]
    signalized: bool
    lines: list[str] = field(default_factory=list)
    ego: dict[str, list[str]] = field(default_factory=dict)
    programs: dict[str, dict[str, Program]] = field(default_factory=dict)
    car_movements: int = 0


def network_files(path: Path) -> tuple[Path, list[Path], Path | None]:
    """``(net file, additional files, sumocfg or None)`` of a ``.sumocfg`` or ``.net.xml``."""
    if not path.is_file():
        raise SimError(f"{path}: no such file")
    if path.name.endswith(".net.xml") or path.name.endswith(".net.xml.gz"):
        return path, [], None
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise SimError(f"cannot read {path}: {exc}") from None
    if root.tag == "net":
        return path, [], None
    table = option_table()
    net, extra = None, []
    for elem in root.iter():
        name = table.get(elem.tag, ("",))[0]
        value = elem.get("value") or ""
        files = [path.parent / p.strip() for p in value.replace(" ", ",").split(",") if p.strip()]
        if name == "net-file" and files:
            net = files[0]
        elif name == "additional-files":
            extra = files
    if net is None:
        raise SimError(f"{path} names no <input><net-file>")
    return net, extra, path


def _lane_classes(lane) -> str:
    allowed = [c for c in MAIN_CLASSES if lane.allows(c)]
    if "passenger" in allowed:
        return "car" + (" bicycle" if "bicycle" in allowed else "")
    return " ".join(allowed[:3]) + " only" if allowed else "no vehicles"


def _report(topo: JunctionTopology, programs: dict[str, dict[str, Program]]) -> JunctionReport:
    net = topo.net
    node = net.getNode(topo.junction_id)
    x, y = node.getCoord()[:2]
    tls = sorted({c.getTLSID() for m in topo.movements for c in _conns(net, m) if c.getTLSID()})
    rep = JunctionReport(
        topo.junction_id,
        node.getType(),
        (float(x), float(y)),
        signalized=bool(tls),
        ego=available(topo),
        programs={t: programs.get(t, {}) for t in tls},
        car_movements=len(car_movements(topo)),
    )
    for in_edge in topo.incoming_edges():
        edge = net.getEdge(in_edge)
        lanes = ", ".join(f"{ln.getIndex()} {_lane_classes(ln)}" for ln in edge.getLanes())
        approach = approach_of_edge(topo, in_edge)
        rep.lines.append(f"  {approach:<6} {in_edge}: {edge.getLaneNumber()} lanes ({lanes})")
        by_turn: dict[tuple[str, str], list[int]] = {}
        for m in topo.movements:
            if m.in_edge == in_edge:
                idx = net.getLane(m.lane_ids[0]).getIndex()
                by_turn.setdefault((m.maneuver, m.out_edge), []).append(idx)
        for (turn, out), idx in sorted(
            by_turn.items(), key=lambda t: MANEUVER_ORDER.index(t[0][0])
        ):
            lanes_from = sorted(set(idx))
            plural = "s" if len(lanes_from) > 1 else ""
            rep.lines.append(
                f"         {turn:<8} -> {out} from lane{plural} {', '.join(map(str, lanes_from))}"
            )
    return rep


def _conns(net, m):
    edge = net.getEdge(m.in_edge)
    return edge.getOutgoing().get(net.getEdge(m.out_edge), [])


def rank_junctions(net_file: Path, extra: list[Path]) -> list[JunctionReport]:
    """Every junction with a car movement, signalized first, then by car movements."""
    net = read_net(str(net_file))
    programs = read_programs([net_file, *extra])
    out = []
    for node in net.getNodes():
        arms = {e.getFromNode().getID() for e in node.getIncoming() if e.getFunction() == ""}
        arms |= {e.getToNode().getID() for e in node.getOutgoing() if e.getFunction() == ""}
        if node.getType() in ("internal", "dead_end") or len(arms) < 3:
            continue  # a dead end, or a mere change of lanes along one road
        topo = JunctionTopology.of(net, node.getID(), geometric=True)
        if not car_movements(topo):
            continue
        out.append(_report(topo, programs))
    out.sort(key=lambda r: (not r.signalized, -r.car_movements, r.junction_id))
    return out


def render(reports: list[JunctionReport], path: Path, junction: str | None = None) -> str:
    """The text ``scenario inspect`` prints."""
    chosen = [r for r in reports if junction is None or r.junction_id == junction]
    signalized = sum(r.signalized for r in reports)
    lines = [f"{path}: {len(reports)} junctions with car movements, {signalized} signalized"]
    for r in chosen:
        lines += ["", f"junction {r.junction_id} ({r.kind}, at {r.xy[0]:.1f}, {r.xy[1]:.1f})"]
        for tls, progs in r.programs.items():
            listed = ", ".join(
                f"{pid} (cycle {p.cycle_s:g} s, longest phase {p.longest_phase_s:g} s)"
                for pid, p in progs.items()
            )
            active = list(progs)[-1] if progs else "none"
            lines.append(f"  signal {tls}: programs {listed or 'none'}; active: {active}")
        lines += r.lines
        ego = "; ".join(f"{a}: {', '.join(ts)}" for a, ts in r.ego.items())
        lines.append(f"  ego (passenger car): {ego}")
    return "\n".join(lines)


def find_junction(reports: list[JunctionReport], junction: str | None) -> JunctionReport:
    """The report of ``junction`` (the top-ranked one when ``None``); SimError if absent."""
    if not reports:
        raise SimError("the network has no junction a passenger car can drive through")
    if junction is None:
        return reports[0]
    for r in reports:
        if r.junction_id == junction:
            return r
    ids = ", ".join(r.junction_id for r in reports[:30])
    raise SimError(f"junction {junction!r} has no car movement here; junctions: {ids}")


def scenario_toml(cfg: Path, junction: str | None, toml_dir: Path, source: str = "") -> str:
    """A ready-to-run scenario TOML for ``junction`` of ``cfg`` (the top-ranked junction when
    ``None``): the ego on its first approach with a left turn (else straight, else any), the
    default start offset, an episode longer than the longest signal phase."""
    net, extra, _ = network_files(cfg)
    rep = find_junction(rank_junctions(net, extra), junction)
    approach, turn = next(iter(rep.ego.items()))[0], None
    for want in ("left", "straight"):
        for a, turns in rep.ego.items():
            if want in turns:
                approach, turn = a, want
                break
        if turn:
            break
    turn = turn or rep.ego[approach][0]
    longest = max(
        (p.longest_phase_s for ps in rep.programs.values() for p in ps.values()), default=0
    )
    duration = min(3600.0, max(120.0, math.ceil(1.5 * longest / 10.0) * 10.0))
    have = "; ".join(f"{a}: {', '.join(ts)}" for a, ts in rep.ego.items())
    rel = os.path.relpath(cfg.resolve(), toml_dir.resolve())
    return f"""# Generated by predguard from {source or cfg.name}: junction {rep.junction_id}.
# Ego movements a passenger car can drive here: {have}
# (`predguard scenario inspect {cfg.name}` lists the lanes and signal programs).
name = "{rep.junction_id}"
description = "{rep.junction_id} of {cfg.name}; ego {turn} from the {approach}."
backend = "sumo"

[network]
type = "file"
sumocfg = "{rel}"
junction_id = "{rep.junction_id}"

[ego]
approach = "{approach}"
turn = "{turn}"
target_speed_mps = 10.0
# start_offset_m left at its default: 80 m before the stop line over as many edges as needed,
# or the road there is when shorter

[episode]
step_s = 0.1
warmup_s = 60.0
duration_s = {duration:.1f}
radius_m = 70.0
"""
