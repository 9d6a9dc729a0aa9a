"""Build a generated junction (``cross`` or ``tee``) with netconvert, cached by the spec's hash.

Geometry (world frame, metres): the junction node ``C`` sits at the origin. Arms are
``S`` (south, along -y), ``N`` (north, +y), ``E`` and ``W``; the east-west arms are rotated by
``network.skew_deg`` (counter-clockwise), so the east arm points along angle ``skew`` and the
west arm along ``180 + skew``. Each arm has an incoming edge ``<A>_in`` (arm end -> ``C``) and an
outgoing edge ``<A>_out`` (``C`` -> arm end) with ``network.lanes`` lanes each, length
``approach_length_m`` and the speed limit. With ``crossings`` on, every edge gets a sidewalk
(lane 0, pedestrians only) and every arm a crossing at ``C``.

Connections are left to netconvert's guess (turnarounds off): left turns from the leftmost
lane, right turns from the rightmost. The signal program is written in a second netconvert
pass (``sim.worlds.sumo.signals``) because it needs netconvert's link indices.

Cache: ``$PREDGUARD_CACHE/nets/<hash>/`` (default ``~/.cache/predguard``), ``<hash>`` of the
network section and :data:`NETGEN_VERSION`. A build goes to a fresh temporary directory that is
renamed into place, so parallel processes never see a half-written net (the loser of a race
discards its copy). Any netconvert failure becomes a one-line :class:`SimError` carrying
netconvert's own error message.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from scenarios.spec import FILE_ONLY_DEFAULTS, Network, NetworkType
from sim.errors import SimError

NETGEN_VERSION = "3"  # 3: protected lefts of an unopposed stem (2: a draft never merged)
"""Bump when the generated XML changes, so stale cached nets are not reused."""

JUNCTION_ID = "C"
SIDEWALK_WIDTH_M = 2.0
CROSSING_WIDTH_M = 4.0
ARMS_BY_TYPE: dict[NetworkType, tuple[str, ...]] = {
    NetworkType.CROSS: ("S", "E", "N", "W"),
    NetworkType.TEE: ("S", "E", "W"),
}
ARM_OF_APPROACH = {"south": "S", "east": "E", "north": "N", "west": "W"}

NETCONVERT_OPTIONS: tuple[str, ...] = (
    "--no-turnarounds",
    "true",
    "--junctions.corner-detail",
    "5",
    "--no-warnings",
    "true",
    "--offset.disable-normalization",
    "true",
)


@dataclass(frozen=True)
class PlainXml:
    """The plain-XML description of a network (file contents as strings)."""

    nodes: str
    edges: str
    connections: str


def cache_root() -> Path:
    """Root of predguard's cache (``$PREDGUARD_CACHE`` or ``~/.cache/predguard``)."""
    env = os.environ.get("PREDGUARD_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "predguard"


def network_hash(network: Network) -> str:
    """Hash of the network section (16 hex digits): the cache key of its net file."""
    # file-only fields stay out, so generated nets keep the hash they had before those existed
    payload = NETGEN_VERSION + network.model_dump_json(exclude=set(FILE_ONLY_DEFAULTS))
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def arm_direction(arm: str, skew_deg: float) -> tuple[float, float]:
    """Unit vector from the junction centre along ``arm``."""
    angle = {"S": -90.0, "N": 90.0, "E": skew_deg, "W": 180.0 + skew_deg}[arm]
    rad = math.radians(angle)
    return math.cos(rad), math.sin(rad)


def plain_xml(network: Network) -> PlainXml:
    """Nodes, edges and crossings of a generated ``cross`` or ``tee`` network."""
    if network.type not in ARMS_BY_TYPE:
        raise SimError(f"network.type must be 'cross' or 'tee' to generate, got {network.type!r}")
    arms = ARMS_BY_TYPE[network.type]
    length = network.approach_length_m
    centre_type = "traffic_light" if network.signals.enabled else "priority"
    nodes = [f'  <node id="{JUNCTION_ID}" x="0.00" y="0.00" type="{centre_type}"/>']
    edges = []
    # without signals the east-west road is the major one
    priority = {"S": 1, "N": 1, "E": 2, "W": 2}
    sidewalk = f' sidewalkWidth="{SIDEWALK_WIDTH_M}"' if network.crossings else ""
    for arm in arms:
        dx, dy = arm_direction(arm, network.skew_deg)
        x, y = dx * length, dy * length
        nodes.append(f'  <node id="{arm}" x="{x:.2f}" y="{y:.2f}" type="priority"/>')
        common = (
            f'numLanes="{network.lanes}" speed="{network.speed_limit_mps:.3f}" '
            f'priority="{priority[arm]}"{sidewalk}'
        )
        edges.append(f'  <edge id="{arm}_in" from="{arm}" to="{JUNCTION_ID}" {common}/>')
        edges.append(f'  <edge id="{arm}_out" from="{JUNCTION_ID}" to="{arm}" {common}/>')
    crossings = []
    if network.crossings:
        for arm in arms:
            crossings.append(
                f'  <crossing node="{JUNCTION_ID}" edges="{arm}_in {arm}_out" '
                f'priority="false" width="{CROSSING_WIDTH_M}"/>'
            )
    return PlainXml(
        nodes="<nodes>\n" + "\n".join(nodes) + "\n</nodes>\n",
        edges="<edges>\n" + "\n".join(edges) + "\n</edges>\n",
        connections="<connections>\n" + "\n".join(crossings) + "\n</connections>\n",
    )


def netconvert_binary() -> str:
    """The ``netconvert`` next to the running interpreter (the venv), else the one on PATH."""
    local = Path(sys.executable).parent / "netconvert"
    if local.exists():
        return str(local)
    found = shutil.which("netconvert")
    if found is None:
        raise SimError("netconvert not found: install eclipse-sumo (pip install eclipse-sumo)")
    return found


def run_netconvert(args: list[str]) -> None:
    """Run netconvert; a failure becomes a one-line SimError with netconvert's message."""
    proc = subprocess.run(
        [netconvert_binary(), *NETCONVERT_OPTIONS, *args],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        raise SimError(f"netconvert failed: {_first_error(proc.stderr + proc.stdout)}")


def _first_error(output: str) -> str:
    lines = [ln.strip() for ln in output.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("Error")]
    picked = errors[0] if errors else (lines[-1] if lines else "no output")
    return picked.removeprefix("Error: ")


def convert_plain(xml: PlainXml, out_dir: Path) -> Path:
    """Write ``xml`` into ``out_dir`` and netconvert it into ``out_dir/net.net.xml``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "plain.nod.xml").write_text(xml.nodes)
    (out_dir / "plain.edg.xml").write_text(xml.edges)
    (out_dir / "plain.con.xml").write_text(xml.connections)
    net = out_dir / "net.net.xml"
    run_netconvert(
        [
            "--node-files",
            str(out_dir / "plain.nod.xml"),
            "--edge-files",
            str(out_dir / "plain.edg.xml"),
            "--connection-files",
            str(out_dir / "plain.con.xml"),
            "--output-file",
            str(net),
        ]
    )
    return net


def build_network(network: Network) -> Path:
    """The net file of a generated network, built on a cache miss; returns its path."""
    from sim.worlds.sumo.signals import write_signal_program  # needs this module's helpers

    final = cache_root() / "nets" / network_hash(network)
    net = final / "net.net.xml"
    if net.exists():
        return net
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", dir=final.parent))
    tmp.chmod(0o755)
    try:
        built = convert_plain(plain_xml(network), tmp)
        if network.signals.enabled:
            tll = write_signal_program(built, network.signals, tmp / "signals.tll.xml")
            run_netconvert(
                ["--sumo-net-file", str(built), "--tllogic-files", str(tll), "-o", str(built)]
            )
        (tmp / "network.json").write_text(network.model_dump_json(indent=2))
        try:
            os.rename(tmp, final)
        except OSError:
            if not net.exists():  # not a lost race: a real failure
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return net


def xml_attr(value: str) -> str:
    """A quoted XML attribute value."""
    return quoteattr(value)
