"""``predguard evaluate``: the paper's Tables I-VI, figures and findings on our data sets.

The first DATA directory is in-distribution, the others shifted, listed by increasing shift
(the last is "the largest shift" in the findings). Needs the ensemble (``DIR/ensemble``);
the EDL model (``DIR/edl``) is used when present. By default it also reports alarm rates at
the calibrated thresholds, which needs ``DIR/calibration.json`` (``--no-alarms`` skips it).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from detectors.base import DetectorError


def register(app: typer.Typer) -> None:
    """Add the ``evaluate`` command to the CLI."""

    @app.command("evaluate")
    def evaluate_command(
        data: Annotated[
            list[Path],
            typer.Argument(help="Data directories: in-distribution first, then shifted ones."),
        ],
        weights: Annotated[Path, typer.Option("--weights", help="Weights directory.")],
        out: Annotated[Path, typer.Option("--out", help="Report directory.")] = Path(
            "logs/evaluate"
        ),
        as_json: Annotated[
            bool, typer.Option("--json", help="Also print the report as JSON on stdout.")
        ] = False,
        alarms: Annotated[
            bool,
            typer.Option("--alarms/--no-alarms", help="Report alarms at calibrated thresholds."),
        ] = True,
        scores: Annotated[
            str | None,
            typer.Option("--scores", help="Comma-separated scores for the alarm table."),
        ] = None,
        max_scenes: Annotated[
            int | None,
            typer.Option(
                "--max-scenes", min=1, max=10**9, help="Use only the first N scenes of each."
            ),
        ] = None,
        figures: Annotated[
            bool, typer.Option("--figures/--no-figures", help="PNG figures.")
        ] = True,
        quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
        predictor: Annotated[
            str,
            typer.Option(
                "--predictor",
                help="grip (Tables I-VI) or a sampling family, e.g. trajectron (Table VII on "
                "the first DATA; --weights: its root or model folder).",
            ),
        ] = "grip",
    ) -> None:
        """Evaluate the failure detector of the weights in --weights on DATA."""
        if predictor != "grip":
            from sim.cli.commands.calibrate import load_windows
            from sim.experiments.offline_generative import evaluate_family

            title = f"Table VII: {predictor} on {data[0].name} (in distribution)"
            fig = evaluate_family(predictor, load_windows(data[0], max_scenes), weights, out, title)
            typer.echo(Path(out / f"table7_{predictor}.md").read_text() if not quiet else "")
            typer.echo(f"wrote {out}/table7_{predictor}.md/.csv/.json ({fig['samples']} samples)")
            return
        from dataclasses import replace

        from detectors.calibration import load_calibration
        from detectors.report import evaluate_sets
        from detectors.report_io import report_json, write_report
        from detectors.scores import get_score
        from sim.cli.commands.calibrate import (
            dataset_names,
            load_weights,
            load_windows,
            predict_dataset,
        )

        wanted = None
        if scores:
            wanted = [get_score(s.strip()).name for s in scores.split(",") if s.strip()]
        calibration = None
        if alarms:
            calibration = load_calibration(weights)  # fail before the slow part
            if wanted is not None:
                missing = [n for n in wanted if n not in calibration.thresholds]
                if missing:
                    raise DetectorError(
                        f"{weights}/calibration.json has no threshold for {', '.join(missing)}"
                    )
                calibration = replace(
                    calibration, thresholds={n: calibration.thresholds[n] for n in wanted}
                )
        ens, edl = load_weights(weights)
        if ens is None:
            raise DetectorError(
                f"weights at {weights} hold no ensemble; expected {weights}/ensemble/"
            )
        sets = []
        names = dataset_names(data)
        progress = None
        if not quiet:
            from tqdm import tqdm

            progress = tqdm(total=len(data), desc="data sets", unit="set")
        for path, name in zip(data, names, strict=True):
            windows = load_windows(path, max_scenes)
            sets.append(predict_dataset(name, windows, ens, edl, progress=not quiet))
            if progress is not None:
                progress.update(1)
        if progress is not None:
            progress.close()
        report = evaluate_sets(sets, calibration=calibration)
        paths = write_report(report, out, figures=figures)
        if as_json:
            typer.echo(json.dumps(report_json(report), indent=2))
        else:
            typer.echo(f"wrote {paths['md']} ({len(report.tables)} tables)")
            for f in report.findings:
                typer.echo(f"  {f.verdict:13s} {f.claim}")
