"""``predguard evaluate``: the paper's Tables I-VI, figures and findings on our data sets.

The first DATA directory is in-distribution, the others shifted, listed by increasing shift
(the last is "the largest shift" in the findings). Needs the ensemble (``DIR/ensemble``);
the EDL model (``DIR/edl``) is used when present. By default it also reports alarm rates at
the calibrated thresholds, which needs ``DIR/calibration.json`` (``--no-alarms`` skips it).

``--predictor pgp`` instead writes Table VIII (``detectors.table_pgp``) for the PGP-style
ensemble of ``--weights`` on the first DATA directory, beside the kinematic baseline's and
GRIP+++'s minADE on the same samples.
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
                "--max-scenes",
                min=1,
                max=10**9,
                help="Use only the first N scenes of each (pgp: N scenes evenly spaced).",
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
                help="grip (Tables I-VI), pgp (Table VIII) or another sampling family, e.g. "
                "trajectron (Table VII on the first DATA; --weights: its root or model folder).",
            ),
        ] = "grip",
    ) -> None:
        """Evaluate the failure detector of the weights in --weights on DATA."""
        if predictor == "pgp":
            _evaluate_pgp(data[0], weights, out, max_scenes, quiet)
            return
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


def _evaluate_pgp(data: Path, weights: Path, out: Path, max_scenes: int | None, quiet: bool):
    """Table VIII of the pgp ensemble in ``weights`` on the target samples of ``data``."""
    import time

    import numpy as np

    from detectors.table_pgp import table8, write_table8
    from predictors import registry
    from predictors.base import FRAME_DT_S, Prediction
    from predictors.data.dataset import read_manifest
    from predictors.pgp.checkpoint import load_predictor
    from sim.cli.commands.calibrate import load_windows
    from sim.cli.commands.train import network_file

    windows = load_windows(data, None)
    if max_scenes is not None and windows.num_scenes > max_scenes:
        # evenly spaced: every episode of the set contributes, not only the first ones
        pick = np.linspace(0, windows.num_scenes - 1, max_scenes).round().astype(np.int64)
        windows = windows.subset(np.unique(pick))
    pgp = load_predictor(registry.model_dir("pgp", weights), network_file(read_manifest(data)))
    baselines = {"kinematic": registry.load("kinematic"), "GRIP+++": registry.load("grip")}
    parts: dict[str, list] = {"per": [], "uc": [], "fut": []}
    base_ade: dict[str, list] = {name: [] for name in baselines}
    t0 = time.perf_counter()
    scenes = range(windows.num_scenes)
    if not quiet:
        from tqdm import tqdm

        scenes = tqdm(scenes, desc="pgp scenes", unit="scene")
    for i in scenes:
        inp = windows.scene(i)
        m = windows.agent_mask[i]
        tgt = windows.target[i, m] & np.isfinite(windows.future[i, m]).all(axis=(1, 2))
        if not tgt.any():
            continue
        samples, ok = pgp.sample(inp)
        ids = inp.ids[tgt]
        parts["per"].append(pgp.cluster(samples[:, tgt], ok[tgt], ids, unified=False))
        parts["uc"].append(pgp.cluster(samples[:, tgt], ok[tgt], ids, unified=True))
        fut = windows.future[i, m][tgt].astype(np.float64)
        parts["fut"].append(fut)
        for name, b in baselines.items():
            p = b.predict(inp).select(np.flatnonzero(tgt))
            d = np.linalg.norm(p.traj - fut[None, :, None], axis=-1).mean(-1)
            base_ade[name].append(d.min(axis=(0, 2)))
    seconds = time.perf_counter() - t0
    if not parts["fut"]:
        raise DetectorError(f"{data}: no target samples to evaluate")

    def joined(preds: list[Prediction]) -> Prediction:
        return Prediction(
            probs=np.concatenate([p.probs for p in preds], axis=1),
            traj=np.concatenate([p.traj for p in preds], axis=1),
            valid=np.concatenate([p.valid for p in preds]),
            ids=np.concatenate([p.ids for p in preds]),
            source=preds[0].source,
            mode_names=None,
        )

    per, uc = joined(parts["per"]), joined(parts["uc"])
    future = np.concatenate(parts["fut"])
    entries = table8(per, uc, future)
    by = {(e.row, e.column): e for e in entries}
    kin = float(np.concatenate(base_ade["kinematic"]).mean())
    notes = [
        f"minADE on the same {len(future)} samples: kinematic {kin:.3f} m (4 maneuvers), "
        f"GRIP+++ {float(np.concatenate(base_ade['GRIP+++']).mean()):.3f} m (K x 4), "
        f"PGP single member {by[('(mean)minADE', 'single')].metric_mean:.3f} m (10 clusters; "
        f"{1 - by[('(mean)minADE', 'single')].metric_mean / kin:.0%} below kinematic), "
        f"PGP minmin {by[('minminADE', 'ensemble')].metric_mean:.3f} m (K x 10), "
        f"PGP unified {by[('minADE (uc)', 'ensemble')].metric_mean:.3f} m (10 clusters).",
        f"{pgp.members} members, {pgp.samples} samples per member, "
        f"{pgp.cfg.clusters} clusters ({pgp.clustering} K-means on "
        + (
            "all frames"
            if pgp.frames is None
            else "the positions at "
            + ", ".join(f"{(f + 1) * FRAME_DT_S:g}" for f in pgp.frames)
            + " s"
        )
        + f", {pgp.n_init} k-means++ start(s)"
        + (
            f" pruned to each set's best after {pgp.prune_after} update(s)"
            if pgp.n_init > 1 and pgp.prune_after is not None
            else ""
        )
        + f", at most {pgp.max_iter} Lloyd updates, seed {pgp.seed}); "
        f"{seconds:.0f} s for {windows.num_scenes} scenes.",
    ]
    header = (
        f"Data: `{data}` ({windows.num_scenes} scenes"
        + (" evenly spaced over the set" if max_scenes else "")
        + f", {len(future)} target samples); weights: `{weights}`."
    )
    paths = write_table8(entries, out, header, notes)
    typer.echo(f"wrote {paths['md']}")
    for line in Path(paths["md"]).read_text().splitlines():
        if line.startswith("|") or line.startswith("- "):
            typer.echo(line)
