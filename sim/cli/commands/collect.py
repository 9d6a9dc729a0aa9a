"""``predguard collect``: roll out episodes of a scenario and write a shard data set."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sim.cli.commands.scenario import ScenarioArg, ShiftAxesOption, ShiftOption
from sim.cli.interrupt import interruptible
from sim.cli.options import SEED_MAX, check_seed_range, finite


def register(app: typer.Typer) -> None:
    """Add the ``collect`` command to the CLI."""

    @app.command("collect")
    def collect_command(
        file: ScenarioArg,
        out: Annotated[Path, typer.Option("--out", help="Data directory to write (or resume).")],
        episodes: Annotated[
            int, typer.Option("--episodes", min=1, max=1_000_000, help="Number of episodes.")
        ] = 10,
        shift: ShiftOption = 0.0,
        shift_axes: ShiftAxesOption = None,
        seed: Annotated[
            int,
            typer.Option("--seed", min=0, max=SEED_MAX, help="Base seed; episode i uses seed+i."),
        ] = 0,
        workers: Annotated[
            int, typer.Option("--workers", min=1, max=256, help="Worker processes.")
        ] = 1,
        stride_s: Annotated[
            float,
            typer.Option(
                "--stride-s", callback=finite, help="Seconds between windows of an episode."
            ),
        ] = 1.0,
        ego: Annotated[
            bool | None,
            typer.Option(
                "--ego/--no-ego",
                help="Drive a speed-keeping ego (default: the scenario's ego.enabled).",
            ),
        ] = None,
        tracking: Annotated[
            bool,
            typer.Option(
                "--tracking/--no-tracking",
                help="Histories are the tracker's tracks, as the closed loop's predictor sees "
                "them (futures and labels stay the tracked agent's ground truth). "
                "--no-tracking: raw detections (collections before 2026-12-17).",
            ),
        ] = True,
        quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    ) -> None:
        """Collect scene windows (observed history, true future, maneuver labels) from FILE."""
        from scenarios import parse_axes
        from sim.experiments.collect import collect, summary_lines
        from sim.experiments.spec import RunSpec

        check_seed_range(seed, episodes)

        scenario = RunSpec(file, parse_axes(shift_axes)).scenario_at(shift)
        if ego is not None and ego != scenario.ego.enabled:
            scenario = scenario.model_copy(
                update={"ego": scenario.ego.model_copy(update={"enabled": ego})}
            )

        def kept() -> str:
            sidecars = Path(out).glob("episode_*.json") if Path(out).is_dir() else ()
            done = sum(not p.name.endswith(".failed.json") for p in sidecars)
            return (
                f"kept {done} finished episodes in {out} (listed in its manifest); "
                "run the same command again to resume"
            )

        with interruptible(kept):
            manifest = collect(
                scenario,
                out,
                episodes=episodes,
                seed=seed,
                workers=workers,
                stride_s=stride_s,
                progress=not quiet,
                tracking=tracking,
            )
        typer.echo(f"wrote {out}")
        for line in summary_lines(manifest):
            typer.echo(line)
