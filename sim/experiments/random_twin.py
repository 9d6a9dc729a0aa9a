"""The random twin of a gate policy in a sweep: ``random:auto`` falls back at random at the
fallback rate of the first ``gated:``/``task:`` policy of the sweep, ``random:auto=POLICY`` at
the named one's (its rate is the mean gate fallback fraction of that policy's finished cells
at the same level). Used by the sweep (to run the twin after its gate) and by its report (to
pair the two)."""

from __future__ import annotations

from collections.abc import Sequence

from sim.errors import SimError

AUTO = "random:auto"


def auto_target(policy: str, policies: Sequence[str]) -> str | None:
    """The gate policy whose fallback rate ``policy`` matches: ``random:auto`` the first
    ``gated:``/``task:`` policy of ``policies``, ``random:auto=POLICY`` that one; ``None``
    for other policies.

    Raises:
        SimError: ``random:auto`` without a gate policy, or ``=POLICY`` naming no gate policy
            of ``policies``.
    """
    from sim.gating.policies import needs_calibration

    if policy != AUTO and not policy.startswith(AUTO + "="):
        return None
    gates = [p for p in policies if needs_calibration(p)]
    name = policy[len(AUTO) + 1 :] if policy != AUTO else (gates[0] if gates else "")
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
