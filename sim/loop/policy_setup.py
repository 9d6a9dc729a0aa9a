"""The loop's policy: the object behind a policy name, and the scores it needs each step."""

from __future__ import annotations

from detectors.calibration import Calibration
from detectors.scores import score_names
from sim.gating.policies import Policy, make_policy


def step_score_names(policy: Policy, recording: bool) -> tuple[str, ...] | None:
    """The scores the loop computes every step: those the policy declares
    (:attr:`Policy.required_scores`), or ``None`` (every applicable score) when recording."""
    return None if recording else policy.required_scores


def resolve_policy(
    policy: Policy | str, calibration: Calibration | None, dt_s: float, hold_s: float
) -> Policy:
    """The policy object for ``policy`` (a name or a ready :class:`Policy`).

    ``gated:SCORE`` takes :meth:`Calibration.policy_thresholds`: the gate-level threshold of
    SCORE (calibrated on the per-step maximum over relevant agents, ``predguard
    calibrate-gate``) when the calibration has one, else its per-agent threshold;
    ``task:SCORE`` its own gate-level ``task:SCORE`` threshold, else SCORE's.
    """
    if isinstance(policy, Policy):
        return policy
    thresholds = calibration.policy_thresholds() if calibration is not None else None
    return make_policy(
        policy, thresholds=thresholds, score_names=score_names(), dt_s=dt_s, hold_s=hold_s
    )
