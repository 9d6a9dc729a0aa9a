"""Every (member, mode) trajectory of some agents as its own hypothesis: what the task gate
weighs (:mod:`sim.gating.task`), unlike the planners' primary and alternative hypotheses
(:func:`sim.planning.hypotheses.build_hypotheses`)."""

from __future__ import annotations

import numpy as np

from predictors.base import Prediction
from sim.planning.hypotheses import Hypotheses
from sim.planning.trajectories import headings_along
from sim.types import Snapshot


def mode_hypotheses(
    observed: Snapshot, prediction: Prediction, pred_rows: np.ndarray, obs_rows: np.ndarray
) -> Hypotheses:
    """Every (member, mode) trajectory of some agents as its own hypothesis, margin 0.

    Args:
        observed: the observed snapshot (current positions, headings, sizes).
        prediction: the prediction holding the agents.
        pred_rows: ``(A,)`` the agents' rows in ``prediction``.
        obs_rows: ``(A,)`` the same agents' rows in ``observed``.

    Returns:
        ``H = A * K * Z`` hypotheses in (agent, member, mode) order: hypothesis ``(a * K + k)
        * Z + z`` is now plus ``prediction.traj[k, pred_rows[a], z]`` (``T + 1`` frames), with
        the agent's size and the heading along the trajectory; ``in_lane``, ``primary`` and
        ``trailing`` are left unset (``None``).
    """
    k, _, z, t = prediction.traj.shape[:4]
    a = int(np.asarray(pred_rows).size)
    traj = prediction.traj[:, pred_rows]  # (K, A, Z, T, 2)
    xy = np.empty((a, k, z, t + 1, 2))
    xy[:, :, :, 0] = observed.xy[obs_rows][:, None, None]
    xy[:, :, :, 1:] = traj.transpose(1, 0, 2, 3, 4)
    xy = xy.reshape(a * k * z, t + 1, 2)
    src = np.repeat(np.asarray(obs_rows), k * z)
    return Hypotheses(
        xy=xy,
        heading=headings_along(xy, observed.heading[src]),
        size=observed.size[src],
        margin=np.zeros((xy.shape[0], t + 1)),
        agent_id=observed.ids[src].astype(np.int64),
    )
