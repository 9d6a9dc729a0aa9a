"""``predguard run``: one closed-loop episode; prints its metrics (``--json``: one object)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from predictors.registry import families
from sim.cli.commands.scenario import ScenarioArg, ShiftAxesOption, ShiftOption
from sim.cli.interrupt import interruptible
from sim.cli.options import SEED_MAX

if TYPE_CHECKING:
    from sim.experiments.spec import RunSpec

PredictorOption = Annotated[
    str,
    typer.Option(
        help=f"Predictor: a registered family ({', '.join(sorted(families()))}) "
        "or module:attr (a class)."
    ),
]
WeightsOption = Annotated[
    Path | None,
    typer.Option(help="Weights directory (default: the shipped weights); holds calibration.json."),
]
CalibrationOption = Annotated[
    Path | None,
    typer.Option(help="Directory with calibration.json (default: the weights directory)."),
]


def run_spec(
    scenario: str,
    shift_axes: str | None,
    predictor: str,
    weights: Path | None,
    calibration: Path | None,
    predict_every: int,
    **extra,
) -> RunSpec:
    """The :class:`~sim.experiments.spec.RunSpec` of the options ``run`` and ``sweep`` share
    (``extra``: further RunSpec fields); ScenarioError for unknown shift axes."""
    from scenarios import parse_axes
    from sim.experiments.spec import RunSpec

    return RunSpec(
        scenario,
        parse_axes(shift_axes),
        predictor,
        None if weights is None else str(weights),
        None if calibration is None else str(calibration),
        predict_every,
        **extra,
    )


def format_metrics(metrics: dict) -> str:
    width = max(len(k) for k in metrics)
    lines = []
    for key, value in metrics.items():
        if isinstance(value, float):
            value = f"{value:.4g}" if math.isfinite(value) else str(value)
        lines.append(f"{key:<{width}}  {value}")
    return "\n".join(lines)


def register(app: typer.Typer) -> None:
    @app.command("run")
    def run(
        scenario: ScenarioArg,
        shift: ShiftOption = 0.0,
        shift_axes: ShiftAxesOption = None,
        seed: Annotated[int, typer.Option(min=0, max=SEED_MAX, help="Episode seed.")] = 0,
        policy: Annotated[
            str,
            typer.Option(
                help="ungated, gated:SCORE, task:SCORE, fallback, random:RATE[:HOLD_S] or oracle. "
                "gated:SCORE uses the gate threshold of calibration.json (predguard "
                "calibrate-gate) when present, else the per-agent one; task:SCORE (the score "
                "of the agents whose conflict with the ego's crossing is in doubt) its own "
                "gate threshold, else gated:SCORE's."
            ),
        ] = "ungated",
        predictor: PredictorOption = "grip",
        weights: WeightsOption = None,
        calibration: CalibrationOption = None,
        record: Annotated[Path | None, typer.Option(help="Write a Rerun recording (.rrd).")] = None,
        record_detail: Annotated[str, typer.Option(help="Recording detail: low or full.")] = "low",
        predict_every: Annotated[
            int, typer.Option(min=1, max=1000, help="Predict every N steps.")
        ] = 1,
        tracking: Annotated[
            bool,
            typer.Option(
                "--tracking/--no-tracking",
                help="Run the tracker (the default): predictor and planners see tracks; adds "
                "mota, id_switches, track_rmse_m; --record draws the tracks beside ground "
                "truth. --no-tracking: they see the raw detections.",
            ),
        ] = True,
        as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    ) -> None:
        """Drive the ego through one episode and print the safety metrics."""
        from sim.experiments.provenance import provenance, recording_properties
        from sim.experiments.spec import build_components, check_policy
        from sim.experiments.sweep_cells import jsonable
        from sim.gating.policies import needs_calibration
        from sim.loop.closed_loop import run_episode
        from sim.loop.config import LoopConfig
        from sim.loop.result import EpisodeInterrupted

        check_policy(policy)
        spec = run_spec(scenario, shift_axes, predictor, weights, calibration, predict_every)
        sc = spec.scenario_at(shift)
        parts = build_components(spec, need_calibration=needs_calibration(policy))
        prov = provenance(sc, parts.predictor, parts.model_dir, parts.calibration_dir)
        recorder = None
        if record is not None:
            from sim.recording.rerun_recorder import RerunRecorder

            recorder = RerunRecorder(record, detail=record_detail)

        def kept() -> str:
            if record is None:
                return "episode stopped early; its partial metrics are above, nothing written"
            return f"episode stopped early; kept the partial recording {record} (closed)"

        with interruptible(kept):
            try:
                res = run_episode(
                    sc,
                    seed,
                    policy,
                    parts.predictor,
                    parts.detector,
                    parts.calibration,
                    recorder,
                    config=LoopConfig(predict_every=spec.predict_every, tracking=tracking),
                    metadata=recording_properties(prov),
                )
            except EpisodeInterrupted as exc:
                typer.echo(format_metrics(exc.result.metrics), err=True)
                raise KeyboardInterrupt from None
        metrics = {
            "scenario": sc.name,
            "shift_level": sc.shift_level,
            "policy": policy,
            "seed": seed,
            **res.metrics,
        }
        if as_json:
            out = {
                **metrics,
                "timings_s": res.timings_s,
                "inference": prov["inference"],
                "provenance": prov,
            }
            typer.echo(json.dumps(jsonable(out), allow_nan=False))
        else:
            typer.echo(format_metrics(metrics))
            if record is not None:
                typer.echo(f"recording: {record}  (open with: predguard view {record})")
