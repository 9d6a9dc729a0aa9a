"""Which steps deserve a line in the recording's event log (pure, no rerun import).

Collisions every time they are reported; gate, TTC-breach and predictor-fault lines only when
the state changes, so a 30 s fallback is two lines, not 300.
"""

from __future__ import annotations

import numpy as np

from predictors.base import Prediction
from sim.recording.agent_info import agent_label
from sim.types import GateDecision, Snapshot


class EventWatcher:
    """Turns per-step state into event lines ``(level, text)``.

    Args:
        ttc_breach_s: a minimum TTC below this is a "TTC breach", seconds.
    """

    def __init__(self, ttc_breach_s: float = 1.5) -> None:
        self.ttc_breach_s = ttc_breach_s
        self._fallback = False
        self._ttc_breached = False
        self._faulty = False

    def update(
        self,
        truth: Snapshot,
        pred: Prediction | None,
        gate: GateDecision | None,
        min_ttc_s: float,
    ) -> list[tuple[str, str]]:
        """The event lines of this step (level is DEBUG, INFO, WARN or ERROR)."""
        events: list[tuple[str, str]] = []
        for c in truth.collisions:
            parties = f"{c.collider} ({c.collider_kind}) hit {c.victim} ({c.victim_kind})"
            events.append(("ERROR", f"collision ({c.kind}): {parties}"))
        if gate is not None and gate.fallback != self._fallback:
            self._fallback = gate.fallback
            if gate.fallback:
                why = f"{gate.score_name or '-'}={gate.value:.4g} threshold {gate.threshold:.4g}"
                # the agent as the scene labels it ("T18" for track 1000018), so it can be found
                who = agent_label(int(gate.agent_id))
                events.append(("WARN", f"gate ON (fallback, {gate.reason}): {why}, agent {who}"))
            else:
                events.append(("INFO", f"gate OFF (nominal, {gate.reason})"))
        breached = bool(min_ttc_s < self.ttc_breach_s)
        if breached and not self._ttc_breached:
            events.append(
                ("WARN", f"TTC breach: min TTC {min_ttc_s:.2f} s < {self.ttc_breach_s:.2f} s")
            )
        self._ttc_breached = breached
        # A missing prediction is not a fault (the loop may predict at 2 Hz only); invalid
        # agents and the gate's own "fault" reason are.
        invalid = np.flatnonzero(~pred.valid) if pred is not None else np.zeros(0, dtype=int)
        faulty = invalid.size > 0 or (gate is not None and gate.reason == "fault")
        if faulty and not self._faulty:
            what = "reported by the gate"
            if pred is not None and invalid.size:
                which = ", ".join(str(int(i)) for i in pred.ids[invalid][:8])
                what = f"{invalid.size} invalid agent predictions (ids {which})"
            events.append(("ERROR", f"predictor fault: {what}"))
        self._faulty = faulty
        return events
