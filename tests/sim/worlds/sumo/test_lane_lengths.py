"""Declared lane lengths unlike the drawn shapes: positions, speeds and our TTC stay consistent
with SUMO's (its SSM device), on a constructed road whose lanes declare 1.3 x their length."""

from __future__ import annotations

import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from scenarios.spec import Ego, Episode, Network, NetworkType, Scenario
from sim.metrics.episode import EpisodeMetrics
from tests.sim.worlds.sumo.citynet import NETCONVERT

TTC_TOL_S = 0.05  # as tests/sim/loop/test_closed_loop.py: same formulas, same lane geometry
FACTOR = 1.3


def _road(root: Path) -> Path:
    """W -> J -> E, 200 m edges declaring 260 m; slow leaders (4 m/s) ahead of the ego."""
    (root / "r.nod.xml").write_text(
        '<nodes><node id="W" x="-200" y="0"/><node id="J" x="0" y="0" type="priority"/>'
        '<node id="E" x="200" y="0"/><node id="S" x="0" y="-150"/></nodes>'
    )
    (root / "r.edg.xml").write_text(
        "<edges>"
        f'<edge id="w_in" from="W" to="J" numLanes="1" speed="13.9" length="{200 * FACTOR}"/>'
        f'<edge id="j_e" from="J" to="E" numLanes="1" speed="13.9" length="{200 * FACTOR}"/>'
        '<edge id="s_in" from="S" to="J" numLanes="1" speed="13.9" priority="-1"/>'
        "</edges>"
    )
    subprocess.run(
        [
            NETCONVERT,
            "-n",
            str(root / "r.nod.xml"),
            "-e",
            str(root / "r.edg.xml"),
            "-o",
            str(root / "r.net.xml"),
            "--no-turnarounds",
            "true",
        ],
        capture_output=True,
        check=True,
    )
    (root / "r.rou.xml").write_text(
        '<routes><vType id="slow" maxSpeed="4" sigma="0"/>'
        '<flow id="lead" type="slow" from="w_in" to="j_e" begin="0" end="200" period="15"/>'
        "</routes>"
    )
    cfg = root / "r.sumocfg"
    cfg.write_text(
        '<configuration><input><net-file value="r.net.xml"/><route-files value="r.rou.xml"/>'
        "</input></configuration>"
    )
    return cfg


class _ClosingDriver:
    """Hold 10 m/s towards the slower leader until the TTC is 2.2 s, then brake at 3 m/s^2
    down to the leader's speed and hold it (SUMO's device, threshold 3 s, reports a following
    conflict with a clean minimum a few metres behind the leader)."""

    def __init__(self) -> None:
        self.braking = False
        self.done = False

    def __call__(self, snap) -> float | None:
        if not snap.has_ego or self.done:
            return None
        e = snap.ego
        ahead = (snap.xy[:, 0] > snap.xy[e, 0]) & (np.abs(snap.xy[:, 1] - snap.xy[e, 1]) < 1.0)
        if not ahead.any():
            return None
        i = int(np.flatnonzero(ahead)[np.argmin(snap.xy[ahead, 0])])
        gap = snap.xy[i, 0] - snap.xy[e, 0] - 0.5 * (snap.size[i, 0] + snap.size[e, 0])
        dv = snap.speed[e] - snap.speed[i]
        if not self.braking and dv > 0 and gap / dv < 2.2:
            self.braking = True
        if self.braking:
            if dv <= 0.05:
                self.done = True  # from now on hold the speed
                return None
            return -3.0
        return None


def test_speeds_are_in_drawn_metres_and_ttc_agrees_with_sumo(tmp_path: Path) -> None:
    from sim.worlds.sumo.world import SumoWorld

    cfg = _road(tmp_path)
    scenario = Scenario(
        network=Network(type=NetworkType.FILE, sumocfg=str(cfg), junction_id="J"),
        ego=Ego(approach="west", turn="straight", start_offset_m=150.0, target_speed_mps=10.0),
        episode=Episode(warmup_s=40.0, duration_s=30.0, radius_m=250.0),
    )
    out = tmp_path / "ssm.xml"
    world = SumoWorld(scenario, ssm_output=out)
    try:
        snap = world.reset(0)
        metrics = EpisodeMetrics(world.road_map, world.dt_s)
        metrics.update(snap)
        driver = _ClosingDriver()
        prev = snap
        steps = []
        while not world.done:
            accel = driver(snap)
            snap = world.step(accel)
            metrics.update(snap)
            for i, agent in enumerate(snap.ids):
                j = np.flatnonzero(prev.ids == agent)
                if j.size and prev.speed[j[0]] > 1.0 and snap.lane_of.get(int(agent)):
                    moved = np.linalg.norm(snap.xy[i] - prev.xy[j[0]])
                    steps.append(moved / (0.5 * (snap.speed[i] + prev.speed[j[0]]) * world.dt_s))
            prev = snap
        ids = world.sumo_ids
    finally:
        world.close()
    metrics.finish()
    # positions advance speed x step (SUMO's raw speeds would give 1 / 1.3 = 0.77)
    assert np.median(steps) == pytest.approx(1.0, abs=0.02)
    ours = {e.foe_id: e for e in metrics.encounters}
    compared = 0
    for conflict in ET.parse(out).getroot().findall("conflict"):
        node = conflict.find("minTTC")
        if node is None or node.get("value") in (None, "NA"):
            continue
        enc = ours[ids[conflict.get("foe")]]
        assert abs(enc.min_ttc - float(node.get("value"))) <= TTC_TOL_S
        compared += 1
    assert compared >= 1
