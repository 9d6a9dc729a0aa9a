"""``import sim`` registers the environments and loads nothing of the loop."""

from __future__ import annotations

import subprocess
import sys


def test_import_sim_registers_the_envs_without_loading_the_loop():
    code = (
        "import sys, gymnasium, sim\n"
        "ids = ('predguard/Intersection-v0', 'predguard/HighwayIntersection-v0')\n"
        "assert all(i in gymnasium.registry for i in ids)\n"
        "assert gymnasium.spec(ids[1]).kwargs == {'scenario': 'highway_intersection'}\n"
        "heavy = [m for m in ('sim.loop.closed_loop', 'sim.envs.intersection', 'torch', 'libsumo')"
        " if m in sys.modules]\n"
        "assert not heavy, heavy\n"
        "sim.envs.register_envs()  # idempotent: no re-registration warning\n"
    )
    out = subprocess.run(
        [sys.executable, "-W", "error", "-c", code], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
