"""``predguard train``: two-stage training of a GRIP+++ deep ensemble or of the EDL model, or
(``--model pgp``) of the PGP-style lane-graph ensemble on the data set's SUMO network."""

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
        init: Annotated[
            Path | None,
            typer.Option(
                "--init",
                help="grip: start every member from this checkpoint (fine-tuning; same "
                "architecture, member count and head, ensemble or EDL).",
            ),
        ] = None,
        quiet: Annotated[bool, typer.Option("--quiet", help="No progress output.")] = False,
        model: Annotated[
            str, typer.Option("--model", help="Model family: grip, trajectron or pgp.")
        ] = "grip",
        samples_per_epoch: Annotated[
            int,
            typer.Option(
                "--samples-per-epoch", min=1, max=10**8, help="trajectron: samples per member."
            ),
        ] = 6400,
        max_scenes: Annotated[
            int,
            typer.Option(
                "--max-scenes", min=1, max=10**8, help="pgp: training scenes drawn at most."
            ),
        ] = 1000,
    ) -> None:
        """Train on DATA and write config.json, weights.safetensors and metrics.json to OUT."""
        if model == "pgp":
            _train_pgp(
                data,
                out,
                members,
                epochs,
                val_frac,
                seed,
                batch_scenes,
                lr,
                patience,
                threads,
                max_scenes,
                quiet,
            )
            return
        from predictors.base import PredictorError

        if model not in ("grip", "trajectron"):
            raise PredictorError(f"unknown --model {model!r}; use grip, trajectron or pgp")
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
        init_net, init_from, init_sha = None, "", ""
        if init is not None:
            from predictors.checkpoint import WEIGHTS, load_net
            from predictors.data.dataset import file_sha256

            init_net, init_cfg = load_net(init)
            if (init_cfg["model"] == "grip_edl") != edl:
                raise PredictorError(
                    f"--init {init} is a {init_cfg['model']} checkpoint; "
                    f"this run trains {'the EDL model' if edl else 'an ensemble'}"
                )
            init_from, init_sha = str(init), file_sha256(Path(init) / WEIGHTS)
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
            init_from=init_from,
            init_weights_sha256=init_sha,
        )
        if not quiet:
            typer.echo(
                f"{data}: {windows.num_scenes} scenes, {windows.num_samples} target samples; "
                f"training {'the EDL model' if edl else f'{cfg.members} members'}"
            )
        net, metrics = train(windows, cfg, progress=not quiet, init=init_net)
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


def network_file(manifest: dict) -> Path:
    """The SUMO net file of a collected data set's scenario (built into the cache if needed).

    Raises:
        PredictorError: the data set was not collected on SUMO.
        SimError: its file network's ``.sumocfg`` is unreadable or names no net file.
    """
    from predictors.base import PredictorError
    from scenarios.spec import Network

    scenario = manifest.get("scenario") or {}
    if manifest.get("backend") != "sumo" or "network" not in scenario:
        raise PredictorError("the pgp predictor needs a data set collected on a SUMO scenario")
    network = Network.model_validate(scenario["network"])
    if network.sumocfg:
        import tempfile

        from sim.worlds.sumo.sumocfg import prepare_inputs

        # The net file as the world reads it: through the sanitised inputs (the net itself is
        # not copied, so the path outlives the temporary folder).
        with tempfile.TemporaryDirectory(prefix="predguard_net_") as tmp:
            return prepare_inputs(Path(network.sumocfg), Path(tmp)).net_file
    from sim.worlds.sumo.netgen import build_network

    return build_network(network)


def _train_pgp(
    data,
    out,
    members,
    epochs,
    val_frac,
    seed,
    batch_scenes,
    lr,
    patience,
    threads,
    max_scenes,
    quiet,
) -> None:
    from predictors.base import PredictorError
    from predictors.data.dataset import load_dataset, manifest_hash
    from predictors.pgp.checkpoint import save_checkpoint
    from predictors.pgp.lane_graph import load_lane_graph
    from predictors.pgp.train import TrainConfig, train

    if min(epochs, members, batch_scenes, max_scenes) < 1 or not (0 <= val_frac < 1):
        raise PredictorError(
            "need --epochs, --members, --batch-scenes, --max-scenes >= 1 and 0 <= --val-frac < 1"
        )
    windows, manifest = load_dataset(data)
    net_file = network_file(manifest)
    cfg = TrainConfig(
        members=members,
        epochs=epochs,
        batch_scenes=batch_scenes,
        lr=lr,
        val_frac=val_frac,
        max_scenes=max_scenes,
        patience=patience,
        seed=seed,
        threads=threads,
    )
    net, metrics = train(windows, load_lane_graph(net_file), cfg, progress=not quiet)
    save_checkpoint(
        net,
        out,
        data_manifest_hash=manifest_hash(manifest),
        training=cfg.to_dict(),
        metrics={k: v for k, v in metrics.items() if k != "history"},
    )
    (Path(out) / "metrics.json").write_text(json.dumps(metrics, indent=2))
    typer.echo(f"wrote {out} ({metrics['epochs_run']} epochs, {metrics['train_seconds']:.0f} s)")
