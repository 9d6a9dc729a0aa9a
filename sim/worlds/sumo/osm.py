"""``predguard scenario from-osm``: an OpenStreetMap extract -> a ready ``file`` scenario.

- **Network**: netconvert with SUMO's OSM type maps for roads, bicycles (``cycleway=lane``
  becomes a bicycle-only lane) and pedestrians (:data:`TYPE_MAPS`) and the usual options for
  urban junctions (:data:`OSM_OPTIONS`):
  junctions joined (a dual carriageway's crossing is one junction), signals guessed from OSM
  ``traffic_signals`` nodes and joined, simple signals discarded, sidewalks and crossings
  guessed, OSM bicycle lanes and sidewalk tags read, roundabouts and ramps guessed,
  geometry simplified, street names kept. Turnarounds stay (U-turns are movements).
- **Demand**: SUMO's ``randomTrips`` (``$SUMO_HOME/tools``) for cars, bicycles and pedestrians,
  one file each, seeded (:data:`DEMAND`: mean insertion period per kind, seconds), trips from
  the fringe of the extract; vehicle trips are routed and validated by ``duarouter``
  (``--validate``), so every trip the scenario keeps can drive.
- **Scenario**: ``scenario.sumocfg`` and ``scenario.toml`` in ``--out``; the junction is the
  signalized one with the most car movements (:func:`sim.worlds.sumo.inspect.rank_junctions`),
  the ego on its first approach with a left turn (else straight), the default offset.
  Every failure is a one-line SimError (netconvert's or randomTrips' own message).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from sim.errors import SimError
from sim.worlds.sumo.netgen import netconvert_binary

OSM_OPTIONS: tuple[str, ...] = (
    "--geometry.remove",
    "true",
    "--roundabouts.guess",
    "true",
    "--ramps.guess",
    "true",
    "--junctions.join",
    "true",
    "--tls.guess-signals",
    "true",
    "--tls.discard-simple",
    "true",
    "--tls.join",
    "true",
    "--tls.default-type",
    "static",
    "--sidewalks.guess",
    "true",
    "--crossings.guess",
    "true",
    "--osm.bike-access",
    "true",
    "--osm.sidewalks",
    "true",
    "--output.street-names",
    "true",
    "--junctions.corner-detail",
    "5",
    "--no-warnings",
    "true",
)
TYPE_MAPS = (
    "osmNetconvert.typ.xml",
    "osmNetconvertBicycle.typ.xml",
    "osmNetconvertPedestrians.typ.xml",
)
DEMAND: dict[str, float] = {"car": 3.0, "bicycle": 12.0, "pedestrian": 6.0}
"""Mean insertion period of each kind's random trips over the whole extract, seconds."""
DEMAND_END_S = 3600.0
_VCLASS = {"car": "passenger", "bicycle": "bicycle"}


def sumo_home() -> Path:
    """``SUMO_HOME`` of the installed ``eclipse-sumo`` (its ``tools`` hold randomTrips)."""
    env = os.environ.get("SUMO_HOME")
    if env and (Path(env) / "tools" / "randomTrips.py").exists():
        return Path(env)
    try:
        import sumo
    except ImportError:
        raise SimError("SUMO_HOME is not set and the eclipse-sumo package is missing") from None
    return Path(sumo.SUMO_HOME)


def convert_osm(osm: Path, out_dir: Path) -> Path:
    """netconvert ``osm`` with :data:`OSM_OPTIONS` into ``out_dir/net.net.xml``."""
    net = out_dir / "net.net.xml"
    maps = ",".join(str(sumo_home() / "data" / "typemap" / name) for name in TYPE_MAPS)
    proc = subprocess.run(
        [
            netconvert_binary(),
            "--osm-files",
            str(osm),
            "--type-files",
            maps,
            "-o",
            str(net),
            *OSM_OPTIONS,
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0 or not net.exists():
        lines = [ln for ln in (proc.stderr + proc.stdout).splitlines() if ln.strip()]
        errors = [ln for ln in lines if ln.startswith("Error")] or lines[-1:] or ["no output"]
        raise SimError(f"netconvert failed on {osm}: {errors[0].removeprefix('Error: ')}")
    return net


def random_demand(net: Path, out_dir: Path, seed: int = 42) -> list[Path]:
    """One routes file per kind of :data:`DEMAND` (see the module docstring)."""
    home = sumo_home()
    script = home / "tools" / "randomTrips.py"
    env = {**os.environ, "SUMO_HOME": str(home)}
    files = []
    for i, (kind, period) in enumerate(DEMAND.items()):
        out = out_dir / f"{kind}.rou.xml"
        args = [
            sys.executable,
            str(script),
            "-n",
            str(net),
            "-b",
            "0",
            "-e",
            f"{DEMAND_END_S:g}",
            "-p",
            f"{period:g}",
            "--seed",
            str(seed + i),
            "--prefix",
            f"{kind}_",
            "--fringe-factor",
            "10",
            "--min-distance",
            "100",
        ]
        args += ["--validate", "-o", str(out_dir / f"{kind}.trips.xml"), "-r", str(out)]
        if kind == "pedestrian":
            args += ["--pedestrians"]
        else:
            vclass = _VCLASS[kind]
            args += ["--vehicle-class", vclass, "--vclass", vclass]
            args += ["--trip-attributes", 'departLane="best" departSpeed="max"']
        # cwd: randomTrips and duarouter write helper files next to where they run
        proc = subprocess.run(
            args, capture_output=True, text=True, check=False, env=env, cwd=out_dir
        )
        if proc.returncode != 0 or not out.exists():
            tail = [ln for ln in (proc.stderr + proc.stdout).splitlines() if ln.strip()]
            raise SimError(f"randomTrips failed for {kind}: {tail[-1] if tail else 'no output'}")
        files.append(out)
    return files


def write_sumocfg(out_dir: Path, net: Path, routes: list[Path]) -> Path:
    """``out_dir/scenario.sumocfg`` naming ``net`` and ``routes`` (paths relative to it)."""
    cfg = out_dir / "scenario.sumocfg"
    rel = ",".join(os.path.relpath(r, out_dir) for r in routes)
    cfg.write_text(
        "<configuration>\n  <input>\n"
        f'    <net-file value="{os.path.relpath(net, out_dir)}"/>\n'
        + (f'    <route-files value="{rel}"/>\n' if routes else "")
        + "  </input>\n</configuration>\n"
    )
    return cfg


def from_osm(osm: Path, out_dir: Path, seed: int = 42) -> Path:
    """Build the network, demand, ``scenario.sumocfg`` and ``scenario.toml``; returns the TOML.

    Raises:
        SimError: unreadable OSM, a netconvert or randomTrips failure, no signalized or
            car-drivable junction in the extract.
    """
    from sim.worlds.sumo.inspect import scenario_toml

    if not osm.is_file():
        raise SimError(f"{osm}: no such OSM file")
    out_dir.mkdir(parents=True, exist_ok=True)
    net = convert_osm(osm, out_dir)
    routes = random_demand(net, out_dir, seed)
    cfg = write_sumocfg(out_dir, net, routes)
    toml = out_dir / "scenario.toml"
    toml.write_text(scenario_toml(cfg, None, toml.parent, source=f"OpenStreetMap {osm.name}"))
    return toml
