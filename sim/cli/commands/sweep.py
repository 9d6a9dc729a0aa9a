"""``predguard sweep``: every (level, seed, policy) cell; report, CSV and plots in OUT."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sim.cli.commands.run import CalibrationOption, PredictorOption, WeightsOption, run_spec
from sim.cli.commands.scenario import ScenarioArg, ShiftAxesOption
from sim.cli.interrupt import interruptible
from sim.cli.options import SEED_MAX, finite
from sim.errors import SimError


def _floats(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SimError(f"--levels must be comma-separated numbers, got {text!r}") from None
    if not values or any(not 0.0 <= v <= 1.0 for v in values):
        raise SimError(f"--levels must be numbers in [0, 1], got {text!r}")
    return values


def register(app: typer.Typer) -> None:
    @app.command("sweep")
    def sweep(
        scenario: ScenarioArg,
        out: Annotated[Path, typer.Option(help="Output folder (resumed if it has cells).")],
        levels: Annotated[str, typer.Option(help="Shift levels, comma-separated.")] = "0,0.5,1",
        seeds: Annotated[
            int,
            typer.Option(
                min=1, max=SEED_MAX, help="Seeds FIRST_SEED..FIRST_SEED+N-1 per level and policy."
            ),
        ] = 5,
        first_seed: Annotated[
            int,
            typer.Option(
                min=0,
                max=SEED_MAX,
                help="The first seed (e.g. a held-out block 300..399 for a final check).",
            ),
        ] = 0,
        policies: Annotated[
            str,
            typer.Option(
                help="Comma-separated policies: ungated, gated:SCORE, task:SCORE, fallback, "
                "oracle, random:RATE[:HOLD_S] (HOLD_S: seconds per activation, default 1), "
                "random:auto (at the rate of the first gated:/task: "
                "policy) or random:auto=POLICY (at POLICY's), random:spell[=POLICY] (at its rate "
                "and mean spell, the fair twin). gated:SCORE uses the gate "
                "threshold of calibration.json (predguard calibrate-gate) when present, else "
                "the per-agent one; task:SCORE its own, else gated:SCORE's."
            ),
        ] = "ungated,gated:TE,fallback",
        shift_axes: ShiftAxesOption = None,
        workers: Annotated[
            int, typer.Option(min=1, max=256, help="Parallel worker processes.")
        ] = 1,
        executor: Annotated[str, typer.Option(help="local (process pool) or ray.")] = "local",
        address: Annotated[str | None, typer.Option(help="Ray cluster address.")] = None,
        predictor: PredictorOption = "grip",
        weights: WeightsOption = None,
        calibration: CalibrationOption = None,
        predict_every: Annotated[
            int, typer.Option(min=1, max=1000, help="Predict every N steps.")
        ] = 1,
        end_after_cleared_s: Annotated[
            float | None,
            typer.Option(
                min=0.0,
                callback=finite,
                help="End each episode this many seconds after the ego cleared the junction "
                "(default: run to the time limit); cells.csv's `ended` says how each ended.",
            ),
        ] = None,
        share_warmup: Annotated[
            bool,
            typer.Option(
                help="Warm the traffic up once per level and seed and run every policy's "
                "episode in a fork of it (SUMO, local executor); the same cells, faster.",
            ),
        ] = False,
    ) -> None:
        """Sweep the shift dial; finished cells are kept, so an interrupted sweep resumes."""
        from sim.experiments.sweep import run_sweep

        spec = run_spec(
            scenario,
            shift_axes,
            predictor,
            weights,
            calibration,
            predict_every,
            end_after_cleared_s=end_after_cleared_s,
        )

        def kept() -> str:
            from sim.experiments.sweep_cells import read_cells

            cells = read_cells(Path(out)) if Path(out).is_dir() else {}
            ok = sum(r.get("status") == "ok" for r in cells.values())
            return f"kept {ok} finished cells in {out}; run the same command again to resume"

        if first_seed + seeds - 1 > SEED_MAX:
            raise SimError(f"--first-seed {first_seed} + --seeds {seeds} exceeds {SEED_MAX}")
        with interruptible(kept):
            records = run_sweep(
                spec,
                _floats(levels),
                range(first_seed, first_seed + seeds),
                policies.split(","),
                out,
                workers=workers,
                executor=executor,
                address=address,
                share_warmup=share_warmup,
            )
        failed = sum(r.get("status") != "ok" for r in records)
        typer.echo(f"{len(records)} cells ({failed} failed) -> {out}/report.md, cells.csv, *.png")
