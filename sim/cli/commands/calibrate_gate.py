"""``predguard calibrate-gate``: gate-level thresholds from closed-loop episodes.

Runs ``--episodes`` episodes of SCENARIO at shift level 0 (seeds ``--seed``, ``--seed + 1``,
...) driven by ``--policy`` (``ungated``; ``gated:TE`` etc. to calibrate again on gated
rollouts) with the predictor of ``--weights`` and the failure detector, collects the gate
statistics of every score (``SCORE``: per-step maximum over the relevant agents;
``task:SCORE``: over the task-relevant ones) and writes their thresholds into the ``gate``
section of ``DIR/calibration.json``, keeping the per-agent thresholds:

- without ``--target`` (the default method), the ``(1 - --rate)`` quantiles
  (:mod:`sim.experiments.gate_calibration`);
- with ``--target false-alarm|miss``, split conformal with a finite-sample bound of
  ``--rate`` on that rate (:mod:`sim.experiments.gate_conformal`).

``--holdout N`` more episodes on the next seeds, driven alike, report the achieved alarm,
false-alarm and miss rates (default: as many as ``--episodes`` with ``--target``, none
without). ``DIR/calibration.json`` must exist (``predguard calibrate`` first) and belong to
the weights (hash check).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import typer

from sim.cli.options import SEED_MAX, check_seed_range, finite


def _pct(x: float | None) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.3f}"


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
                "--rate",
                callback=finite,
                help="Without --target: the fraction of alarmed steps at level 0; with it: "
                "the bound on the false-alarm or miss rate.",
            ),
        ] = 0.05,
        target: Annotated[
            str | None,
            typer.Option("--target", help="false-alarm or miss: split conformal with that bound."),
        ] = None,
        policy: Annotated[
            str, typer.Option("--policy", help="The policy driving the calibration episodes.")
        ] = "ungated",
        holdout: Annotated[
            int | None,
            typer.Option(
                "--holdout",
                min=0,
                max=1_000_000,
                help="Held-out episodes after the calibration seeds (default: --episodes "
                "with --target, else 0).",
            ),
        ] = None,
        ade_m: Annotated[
            float,
            typer.Option("--ade-m", callback=finite, help="A prediction fails above this ADE (m)."),
        ] = 2.0,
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
        as_json: Annotated[
            bool, typer.Option("--json", help="Print the gate section as one JSON object.")
        ] = False,
    ) -> None:
        """Calibrate the gate statistics (quantile, or conformal with --target)."""
        from detectors.calibration import load_calibration
        from sim.errors import SimError

        n_hold = holdout if holdout is not None else (episodes if target else 0)
        check_seed_range(seed, episodes + n_hold)
        from sim.experiments.gate_calibration import Rollouts, calibrate_gate
        from sim.experiments.spec import RunSpec, check_policy

        if not 0.0 < rate < 1.0:
            raise SimError(f"--rate must be in (0, 1), got {rate}")
        if target is not None and target not in ("false-alarm", "miss"):
            raise SimError(f"--target must be false-alarm or miss, got {target!r}")
        if duration_s is not None and duration_s <= 0:
            raise SimError(f"--duration-s must be positive, got {duration_s}")
        if ade_m <= 0:
            raise SimError(f"--ade-m must be positive, got {ade_m}")
        check_policy(policy)
        root = Path(weights)
        cal = load_calibration(root, check_hash=True)  # one clear line if missing or stale
        overrides = {} if duration_s is None else {"duration_s": float(duration_s)}
        spec = RunSpec(scenario, None, "grip", str(root), str(root), predict_every, overrides)
        seeds = list(range(seed, seed + episodes))
        held = list(range(seed + episodes, seed + episodes + n_hold))
        run = calibrate_gate(
            spec,
            seeds,
            rate=rate,
            workers=workers,
            target=target,
            rollouts=Rollouts(policy=policy, ade_m=ade_m),
            holdout=held,
        )
        gate = run.gate
        path = cal.with_gate(gate).save(root)
        if as_json:
            from sim.experiments.sweep_cells import jsonable

            out = {"path": str(path), "gate": gate.to_json(), "uncalibrated": run.uncalibrated}
            typer.echo(json.dumps(jsonable(out), allow_nan=False))
            return
        collided = sum(bool(r.metrics.get("collision")) for r in run.episodes)
        what = (
            f"target alarm rate {rate:g}"
            if target is None
            else f"conformal bound {rate:g} on the {target} rate"
        )
        typer.echo(
            f"wrote the gate section of {path}: {gate.episodes} {policy} episodes (seeds "
            f"{seeds[0]}..{seeds[-1]}), {gate.steps} steps ({gate.relevant_steps} with a "
            f"relevant agent), {what}; {collided} episode(s) with an ego collision"
        )
        rates = gate.holdout.get("rates", {})
        if held:
            typer.echo(
                f"held out: {len(held)} episodes (seeds {held[0]}..{held[-1]}); per-episode "
                "false-alarm / miss rates (pooled steps), alarm rate over all steps"
            )
        for name, t in gate.thresholds.items():
            per_agent = cal.thresholds.get(name)
            line = f"  {name:15s} gate {t:11.4f}"
            line += "" if per_agent is None else f"  per-agent {per_agent:10.4f}"
            if name in gate.achieved:
                line += f"  (step alarm rate {gate.achieved[name]:.3f})"
            if name in gate.samples:
                line += f"  (n = {gate.samples[name]})"
            if name in rates:
                h = rates[name]
                line += (
                    f"  held out: FA {_pct(h['false_alarm'])} ({_pct(h['false_alarm_pooled'])})"
                    f" miss {_pct(h['miss'])} ({_pct(h['miss_pooled'])})"
                    f" alarm {_pct(h['alarm'])}"
                )
            typer.echo(line)
        for name, why in run.uncalibrated.items():
            typer.echo(f"  {name:15s} not calibrated ({why}): task:{name[5:]} uses {name[5:]}'s")
