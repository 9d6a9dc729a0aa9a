"""The default Rerun blueprint of a predguard recording, built in code.

Layout: the top-down scene on the left; on the right the score plots (one tab per score,
value and calibrated threshold), the gate and ego panels, the relevant agent's maneuver
probabilities, and the event log under the scene.
"""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb


def build_blueprint(
    score_names: Sequence[str] = (),
    focus: tuple[tuple[float, float], float] | None = None,
) -> rrb.Blueprint:
    """The default blueprint; ``score_names`` gives one plot tab per score (else one plot of all).

    ``focus = ((x_m, y_m), radius_m)`` frames the scene on the junction's region of interest
    (the approaches reach much farther, and would shrink the junction to a few pixels).
    Entity paths are those written by :class:`sim.recording.rerun_recorder.RerunRecorder`.
    """
    bounds = None
    if focus is not None:
        (cx, cy), r = focus
        bounds = rrb.VisualBounds2D(x_range=[cx - r, cx + r], y_range=[cy - r, cy + r])
    scene = rrb.Spatial2DView(
        name="Scene (top-down)",
        origin="/",
        contents=["+ /map/**", "+ /world/**", "+ /pred/**"],
        visual_bounds=bounds,
    )
    if score_names:
        score_views: list[rrb.View] = [
            rrb.TimeSeriesView(name=name, origin=f"/scores/{name}") for name in score_names
        ]
        scores: rrb.Container | rrb.View = rrb.Tabs(*score_views, name="Scores (relevant agent)")
    else:
        scores = rrb.TimeSeriesView(name="Scores (relevant agent)", origin="/scores")
    gate = rrb.TimeSeriesView(name="Gate", origin="/gate")
    ego = rrb.TimeSeriesView(name="Ego", origin="/ego")
    probs = rrb.BarChartView(name="Maneuver probs (relevant)", origin="/relevant/maneuver_probs")
    plan = rrb.BarChartView(name="Planned speed (m/s)", origin="/plan/speed_profile_mps")
    events = rrb.TextLogView(name="Events", origin="/events")
    meta = rrb.TextDocumentView(name="Run", origin="/meta")
    left = rrb.Vertical(scene, rrb.Tabs(events, meta), row_shares=[3, 1])
    right = rrb.Vertical(scores, gate, rrb.Tabs(ego, probs, plan), row_shares=[2, 1, 2])
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[3, 2]),
        rrb.TimePanel(timeline="sim_time", state="expanded"),
        collapse_panels=False,
    )
