"""``predguard train``: two-stage training of a GRIP+++ deep ensemble or of the EDL model."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from sim.cli.options import SEED_MAX, finite


def register(app: typer.Typer) -> None:
    """Add the ``train`` command to the CLI."""

    @app.command("train")
    def train_command(
        data: Annotated[
            Path, typer.Argument(help="Data directory written by `predguard collect`.")
        ],
        out: Annotated[Path, typer.Option("--out", help="Checkpoint directory to write.")],
        members: Annotated[
            int, typer.Option("--members", min=1, max=64, help="Ensemble size K.")
        ] = 5,
        edl: Annotated[bool, typer.Option("--edl", help="Train the EDL model (K = 1).")] = False,
        epochs: Annotated[
            int, typer.Option("--epochs", min=1, max=100_000, help="Maximum epochs (both stages).")
        ] = 30,
        stage1_epochs: Annotated[
            int,
            typer.Option(
                "--stage1-epochs", min=-1, max=100_000, help="Regression-only epochs (-1: a third)."
            ),
        ] = -1,
        lambda_man: Annotated[
            float,
            typer.Option(
                "--lambda-man",
                min=0.0,
                max=1e6,
                callback=finite,
                help="Weight of the maneuver loss (eq. 11).",
            ),
        ] = 1.0,
        val_frac: Annotated[
            float,
            typer.Option(
                "--val-frac",
                callback=finite,
                help="Fraction of episodes held out for validation.",
            ),
        ] = 0.2,
        seed: Annotated[
            int,
            typer.Option("--seed", min=0, max=SEED_MAX, help="Seed of split, init and shuffling."),
        ] = 0,
        batch_scenes: Annotated[
            int, typer.Option("--batch-scenes", min=1, max=100_000, help="Scenes per step.")
        ] = 32,
        lr: Annotated[
            float,
            typer.Option("--lr", min=1e-8, max=10.0, callback=finite, help="Adam learning rate."),
        ] = 3e-3,
        patience: Annotated[
            int, typer.Option("--patience", min=1, max=100_000, help="Early-stopping epochs.")
        ] = 6,
        threads: Annotated[
            int, typer.Option("--threads", min=1, max=256, help="Torch threads.")
        ] = 2,
        blocks: Annotated[
            int, typer.Option("--blocks", min=1, max=16, help="Graph-temporal blocks.")
        ] = 2,
        hidden: Annotated[
            int, typer.Option("--hidden", min=1, max=1024, help="Graph block width C.")
        ] = 32,
        decoder_hidden: Annotated[
            int, typer.Option("--decoder-hidden", min=1, max=1024, help="GRU decoder width H.")
        ] = 32,
        quiet: Annotated[bool, typer.Option("--quiet", help="No progress output.")] = False,
        model: Annotated[
            str, typer.Option("--model", help="Model family: grip or trajectron.")
        ] = "grip",
        samples_per_epoch: Annotated[
            int, typer.Option("--samples-per-epoch", help="trajectron: samples per member.")
        ] = 6400,
    ) -> None:
        """Train on DATA and write config.json, weights.safetensors and metrics.json to OUT."""
        from predictors.base import PredictorError
        from predictors.checkpoint import save_checkpoint
        from predictors.data.dataset import load_dataset, manifest_hash
        from predictors.grip.model import GripConfig
        from predictors.grip.train import TrainConfig, train

        if min(epochs, members, batch_scenes, blocks, hidden, decoder_hidden) < 1 or not (
            0 <= val_frac < 1
        ):
            raise PredictorError(
                "need --epochs, --members, --batch-scenes, --blocks, --hidden, --decoder-hidden"
                " >= 1 and 0 <= --val-frac < 1"
            )
        if model == "trajectron":
            from predictors.trajectron import train as tj

            tj_cfg = tj.TrainConfig(
                members=members, epochs=epochs, samples_per_epoch=samples_per_epoch,
                val_frac=val_frac, seed=seed, lr=lr, patience=patience, threads=threads,
            )  # fmt: skip
            typer.echo(tj.train_to_dir(data, out, tj_cfg, progress=not quiet)[1])
            return
        if model != "grip":
            raise PredictorError(f"unknown --model {model!r}; expected grip or trajectron")
        windows, manifest = load_dataset(data)
        cfg = TrainConfig(
            members=1 if edl else members,
            edl=edl,
            epochs=epochs,
            stage1_epochs=stage1_epochs,
            lambda_man=lambda_man,
            val_frac=val_frac,
            seed=seed,
            batch_scenes=batch_scenes,
            lr=lr,
            patience=patience,
            threads=threads,
            arch=GripConfig(hidden=hidden, decoder_hidden=decoder_hidden, blocks=blocks),
        )
        if not quiet:
            typer.echo(
                f"{data}: {windows.num_scenes} scenes, {windows.num_samples} target samples; "
                f"training {'the EDL model' if edl else f'{cfg.members} members'}"
            )
        net, metrics = train(windows, cfg, progress=not quiet)
        save_checkpoint(
            net,
            out,
            edl=edl,
            data_manifest_hash=manifest_hash(manifest),
            training=cfg.to_dict(),
            metrics={k: v for k, v in metrics.items() if k != "history"},
        )
        (Path(out) / "metrics.json").write_text(json.dumps(metrics, indent=2))
        val = metrics["val"]
        typer.echo(
            f"wrote {out} ({metrics['epochs_run']} epochs, {metrics['train_seconds']:.0f} s)"
        )
        if val:
            typer.echo(
                "validation: accuracy "
                + " ".join(f"{a:.3f}" for a in val["accuracy"])
                + " | ADE "
                + " ".join(f"{a:.2f}" for a in val["ade"])
                + " m | FDE "
                + " ".join(f"{a:.2f}" for a in val["fde"])
                + " m"
            )
