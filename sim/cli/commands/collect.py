"""``predguard collect``: roll out episodes of a scenario and write a shard data set."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sim.cli.commands.scenario import ScenarioArg, ShiftAxesOption, ShiftOption


def register(app: typer.Typer) -> None:
    """Add the ``collect`` command to the CLI."""

    @app.command("collect")
    def collect_command(
        file: ScenarioArg,
        out: Annotated[Path, typer.Option("--out", help="Data directory to write (or resume).")],
        episodes: Annotated[int, typer.Option("--episodes", help="Number of episodes.")] = 10,
        shift: ShiftOption = 0.0,
        shift_axes: ShiftAxesOption = None,
        seed: Annotated[int, typer.Option("--seed", help="Base seed; episode i uses seed+i.")] = 0,
        workers: Annotated[int, typer.Option("--workers", help="Worker processes.")] = 1,
        stride_s: Annotated[
            float, typer.Option("--stride-s", help="Seconds between windows of an episode.")
        ] = 1.0,
        ego: Annotated[
            bool | None,
            typer.Option(
                "--ego/--no-ego",
                help="Drive a speed-keeping ego (default: the scenario's ego.enabled).",
            ),
        ] = None,
        quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    ) -> None:
        """Collect scene windows (observed history, true future, maneuver labels) from FILE."""
        from scenarios import parse_axes
        from sim.experiments.collect import collect, summary_lines
        from sim.experiments.spec import RunSpec

        scenario = RunSpec(file, parse_axes(shift_axes)).scenario_at(shift)
        if ego is not None and ego != scenario.ego.enabled:
            scenario = scenario.model_copy(
                update={"ego": scenario.ego.model_copy(update={"enabled": ego})}
            )
        manifest = collect(
            scenario,
            out,
            episodes=episodes,
            seed=seed,
            workers=workers,
            stride_s=stride_s,
            progress=not quiet,
        )
        typer.echo(f"wrote {out}")
        for line in summary_lines(manifest):
            typer.echo(line)
