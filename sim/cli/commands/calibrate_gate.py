"""``predguard calibrate-gate``: gate-level thresholds from in-distribution closed-loop episodes.

Runs ``--episodes`` ungated episodes of SCENARIO at shift level 0 (seeds ``--seed``,
``--seed + 1``, ...) with the predictor of ``--weights`` and the failure detector, collects the
per-step maximum of every score over the gate's relevant agents and writes the ``(1 -
--rate)`` quantiles into the ``gate`` section of ``DIR/calibration.json``, keeping the
per-agent thresholds (see :mod:`sim.experiments.gate_calibration`). ``DIR/calibration.json`` must
exist (``predguard calibrate`` first) and belong to the weights (hash check).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sim.cli.options import SEED_MAX, check_seed_range, finite


def register(app: typer.Typer) -> None:
    """Add the ``calibrate-gate`` command to the CLI."""

    @app.command("calibrate-gate")
    def calibrate_gate_command(
        weights: Annotated[
            Path, typer.Option("--weights", help="Weights directory holding calibration.json.")
        ],
        scenario: Annotated[
            str, typer.Argument(help="In-distribution scenario (preset name or TOML path).")
        ] = "sumo_cross",
        episodes: Annotated[
            int,
            typer.Option("--episodes", min=1, max=1_000_000, help="Closed-loop episodes to run."),
        ] = 16,
        seed: Annotated[
            int,
            typer.Option(
                "--seed", min=0, max=SEED_MAX, help="First seed (keep them apart from test seeds)."
            ),
        ] = 1000,
        rate: Annotated[
            float,
            typer.Option(
                "--rate", callback=finite, help="Target fraction of alarmed steps at level 0."
            ),
        ] = 0.05,
        workers: Annotated[
            int, typer.Option("--workers", min=1, max=256, help="Worker processes.")
        ] = 1,
        duration_s: Annotated[
            float | None,
            typer.Option(
                "--duration-s", callback=finite, help="Override the episode duration (seconds)."
            ),
        ] = None,
        predict_every: Annotated[
            int, typer.Option("--predict-every", min=1, max=1000, help="Predict every N steps.")
        ] = 1,
    ) -> None:
        """Calibrate the gate's per-step maximum at --rate alarms on in-distribution episodes."""
        from detectors.calibration import load_calibration

        check_seed_range(seed, episodes)
        from sim.errors import SimError
        from sim.experiments.gate_calibration import calibrate_gate
        from sim.experiments.spec import RunSpec

        if not 0.0 < rate < 1.0:
            raise SimError(f"--rate must be in (0, 1), got {rate}")
        if duration_s is not None and duration_s <= 0:
            raise SimError(f"--duration-s must be positive, got {duration_s}")
        root = Path(weights)
        cal = load_calibration(root, check_hash=True)  # one clear line if missing or stale
        overrides = {} if duration_s is None else {"duration_s": float(duration_s)}
        spec = RunSpec(scenario, None, "grip", str(root), str(root), predict_every, overrides)
        seeds = list(range(seed, seed + episodes))
        gate, runs = calibrate_gate(spec, seeds, rate=rate, workers=workers)
        path = cal.with_gate(gate).save(root)
        collided = sum(bool(r.metrics.get("collision")) for r in runs)
        typer.echo(
            f"wrote the gate section of {path}: {gate.episodes} episodes (seeds {seeds[0]}.."
            f"{seeds[-1]}), {gate.steps} steps ({gate.relevant_steps} with a relevant agent), "
            f"target alarm rate {rate:g}; {collided} episode(s) with an ego collision"
        )
        for name, t in gate.thresholds.items():
            per_agent = cal.thresholds.get(name, float("nan"))
            typer.echo(
                f"  {name:10s} gate {t:10.4f}  per-agent {per_agent:10.4f}  "
                f"(step alarm rate {gate.achieved[name]:.3f})"
            )
