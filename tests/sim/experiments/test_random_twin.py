"""The random twins' rate and spell from a gate's finished cells (sim/experiments/random_twin)."""

from __future__ import annotations

import pytest

from sim.errors import SimError
from sim.experiments.random_twin import auto_spell, auto_target, resolve_twin


def cell(policy: str, level: float, frac: float, dur: float, acts: int, ok: bool = True) -> dict:
    metrics = {"gate_fallback_fraction": frac, "duration_s": dur, "gate_activations": acts}
    return {"policy": policy, "level": level, "status": "ok" if ok else "error", "metrics": metrics}


RECORDS = [
    cell("gated:TE", 1.0, 0.5, 100.0, 10),  # 50 s over 10 spells
    cell("gated:TE", 1.0, 0.2, 50.0, 2),  # 10 s over 2 spells
    cell("gated:TE", 1.0, 0.9, 100.0, 1, ok=False),  # a failed cell counts for nothing
    cell("gated:TE", 0.0, 0.1, 100.0, 100),  # another level
    cell("task:TE", 1.0, 0.0, 100.0, 0),  # a gate that never fell back
]


def test_spell_pools_seconds_over_activations() -> None:
    assert auto_spell(RECORDS, 1.0, "gated:TE") == pytest.approx(60.0 / 12)
    assert auto_spell(RECORDS, 0.0, "gated:TE") == pytest.approx(0.1)
    assert auto_spell(RECORDS, 1.0, "task:TE") == 1.0  # no activation: the default hold


def test_resolve_twin_rate_alone_or_rate_and_spell() -> None:
    rate = (0.5 + 0.2) / 2
    assert resolve_twin("random:auto", RECORDS, 1.0, "gated:TE") == f"random:{rate:.6f}"
    assert resolve_twin("random:spell", RECORDS, 1.0, "gated:TE") == f"random:{rate:.6f}:5.000"
    assert resolve_twin("random:spell=task:TE", RECORDS, 1.0, "task:TE") == "random:0.000000:1.000"


def test_spell_twin_targets_its_gate() -> None:
    pols = ["gated:TE", "task:TE", "random:spell", "random:spell=task:TE"]
    assert auto_target("random:spell", pols) == "gated:TE"
    assert auto_target("random:spell=task:TE", pols) == "task:TE"
    assert auto_target("random:0.3:2", pols) is None
    with pytest.raises(SimError, match="needs its gate policy"):
        auto_target("random:spell", ["ungated"])
