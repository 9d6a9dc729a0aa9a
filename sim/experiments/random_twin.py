"""The random twin of a gate policy in a sweep: ``random:auto`` falls back at random at the
fallback rate of the first ``gated:``/``task:`` policy of the sweep, ``random:auto=POLICY`` at
the named one's (its rate is the mean gate fallback fraction of that policy's finished cells
at the same level). ``random:spell`` / ``random:spell=POLICY`` match the gate's mean spell
too (``random:RATE:HOLD_S`` with HOLD_S the gate's fallback seconds per activation over those
cells): a twin at the rate alone holds each activation for 1 s and so switches plans more
often than a gate whose spells last longer (docs/results/closed_loop/study_session9). Used by
the sweep (to run the twin after its gate) and by its report (to pair the two)."""

from __future__ import annotations

from collections.abc import Sequence

from sim.errors import SimError

AUTO = "random:auto"
SPELL = "random:spell"
TWINS = (AUTO, SPELL)
DEFAULT_HOLD_S = 1.0  # the spell of a gate that never fell back (its twin never falls back)


def auto_target(policy: str, policies: Sequence[str]) -> str | None:
    """The gate policy whose fallback rate ``policy`` matches: ``random:auto`` (or
    ``random:spell``) the first ``gated:``/``task:`` policy of ``policies``,
    ``random:auto=POLICY`` (``random:spell=POLICY``) that one; ``None`` for other policies.

    Raises:
        SimError: ``random:auto`` without a gate policy, or ``=POLICY`` naming no gate policy
            of ``policies``.
    """
    from sim.gating.policies import needs_calibration

    twin = next((t for t in TWINS if policy == t or policy.startswith(t + "=")), None)
    if twin is None:
        return None
    gates = [p for p in policies if needs_calibration(p)]
    name = policy[len(twin) + 1 :] if policy != twin else (gates[0] if gates else "")
    if name not in gates:
        raise SimError(
            f"{policy} needs its gate policy (gated:SCORE or task:SCORE) in the same sweep"
        )
    return name


def auto_rate(records: Sequence[dict], level: float, gated: str) -> float:
    """Mean gate fallback fraction of ``gated`` at ``level`` over its finished cells."""
    fr = [
        r["metrics"]["gate_fallback_fraction"]
        for r in records
        if r.get("status") == "ok" and r["policy"] == gated and r["level"] == level
    ]
    return float(sum(fr) / len(fr)) if fr else 0.0


def _gate_cells(records: Sequence[dict], level: float, gated: str) -> list[dict]:
    return [
        r["metrics"]
        for r in records
        if r.get("status") == "ok" and r["policy"] == gated and r["level"] == level
    ]


def auto_spell(records: Sequence[dict], level: float, gated: str) -> float:
    """Mean fallback spell of ``gated`` at ``level`` (s): its fallback seconds over its
    activations, pooled over its finished cells; :data:`DEFAULT_HOLD_S` if it never fell
    back."""
    cells = _gate_cells(records, level, gated)
    seconds = sum(m["gate_fallback_fraction"] * m["duration_s"] for m in cells)
    activations = sum(m["gate_activations"] for m in cells)
    return float(seconds / activations) if activations else DEFAULT_HOLD_S


def resolve_twin(policy: str, records: Sequence[dict], level: float, gated: str) -> str:
    """The concrete random policy that ``policy`` (``random:auto...`` or ``random:spell...``)
    runs as at ``level``, matched to ``gated``'s finished cells there: ``random:RATE``, or
    ``random:RATE:HOLD_S`` for a spell twin (the hold at least 0.1 s, one step)."""
    rate = auto_rate(records, level, gated)
    if policy == SPELL or policy.startswith(SPELL + "="):
        return f"random:{rate:.6f}:{max(auto_spell(records, level, gated), 0.1):.3f}"
    return f"random:{rate:.6f}"
