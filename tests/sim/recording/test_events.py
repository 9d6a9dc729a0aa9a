"""The event log's lines: a gate switch names its agent as the scene labels it."""

from __future__ import annotations

import dataclasses

from sim.perception.tracker import TRACK_ID_BASE
from sim.recording.events import EventWatcher
from sim.types import GateDecision
from tests.fakes.recording import make_steps


def test_gate_on_names_a_track_as_its_scene_label_and_a_world_id_as_is() -> None:
    truth = dataclasses.replace(make_steps(1)[0].truth, collisions=())  # gate lines alone
    for agent_id, named in ((TRACK_ID_BASE + 18, "agent T18"), (412, "agent 412")):
        watcher = EventWatcher()
        gate = GateDecision(True, "TE", 1.3, 1.2, agent_id, "alarm")
        lines = watcher.update(truth, None, gate, min_ttc_s=9.0)
        assert lines == [("WARN", f"gate ON (fallback, alarm): TE=1.3 threshold 1.2, {named}")]
        off = watcher.update(truth, None, GateDecision(False, reason="nominal"), min_ttc_s=9.0)
        assert off == [("INFO", "gate OFF (nominal, nominal)")]
