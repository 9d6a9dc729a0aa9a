"""``make demo``: the main job on the embedded defaults, on a fresh machine in minutes.

With the shipped GRIP+++ ensemble and its calibration, it sweeps the in-distribution preset
``sumo_cross`` at shift levels 0, 0.5 and 1 with a few seeds and the policies ``ungated``,
``gated:TE`` and ``fallback``, then records one shifted, gated episode to Rerun. Everything
goes to ``logs/demo/``; the last lines say what was written and how to open it.

Usage: ``python -m sim.cli.demo [--out logs/demo] [--seeds 3] [--workers 2]``
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

from sim.cli.app import USER_ERRORS

LEVELS = (0.0, 0.5, 1.0)
POLICIES = ("ungated", "gated:TE", "fallback")
SCENARIO = "sumo_cross"
RECORDED = {"level": 1.0, "seed": 0, "policy": "gated:TE"}


def record_episode(out: Path, level: float, seed: int, policy: str) -> tuple[Path, dict]:
    """Run one closed-loop episode with a Rerun recording; returns the file and its metrics."""
    from sim.experiments.provenance import provenance, recording_properties
    from sim.experiments.spec import RunSpec, build_components
    from sim.gating.policies import needs_calibration
    from sim.loop.closed_loop import run_episode
    from sim.recording.rerun_recorder import RerunRecorder

    spec = RunSpec(SCENARIO)
    scenario = spec.scenario_at(level)
    parts = build_components(spec, need_calibration=needs_calibration(policy))
    prov = provenance(scenario, parts.predictor, parts.model_dir, parts.calibration_dir)
    path = out / f"{SCENARIO}_shift{level:g}_seed{seed}_{policy.replace(':', '_')}.rrd"
    with RerunRecorder(path, detail="low") as recorder:
        result = run_episode(
            scenario,
            seed,
            policy,
            parts.predictor,
            parts.detector,
            parts.calibration,
            recorder,
            metadata=recording_properties(prov),
        )
    return path, result.metrics


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("logs/demo"))
    parser.add_argument("--seeds", type=int, default=3, help="seeds per (level, policy) cell")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)

    from sim.experiments.spec import RunSpec
    from sim.experiments.sweep import run_sweep
    from sim.experiments.sweep_folder import SweepFolderMismatch

    start = time.perf_counter()
    sweep_dir = args.out / "sweep"
    print(
        f"predguard demo: {SCENARIO} at shift levels {', '.join(f'{v:g}' for v in LEVELS)}, "
        f"{args.seeds} seeds, policies {', '.join(POLICIES)} -> {sweep_dir}",
        flush=True,
    )
    try:
        try:
            records = run_sweep(
                RunSpec(SCENARIO), LEVELS, args.seeds, POLICIES, sweep_dir, workers=args.workers
            )
        except SweepFolderMismatch as exc:  # a demo of older code or weights: start afresh
            print(f"predguard demo: {exc}; starting {sweep_dir} afresh", flush=True)
            shutil.rmtree(sweep_dir)
            records = run_sweep(
                RunSpec(SCENARIO), LEVELS, args.seeds, POLICIES, sweep_dir, workers=args.workers
            )
        print(f"recording one shifted gated episode ({RECORDED}) ...", flush=True)
        rrd, metrics = record_episode(args.out, **RECORDED)
    except USER_ERRORS as exc:
        print(f"predguard demo: error: {exc}", file=sys.stderr)
        return 2
    failed = [r for r in records if r.get("status") != "ok"]
    elapsed = time.perf_counter() - start

    print()
    print((sweep_dir / "report.md").read_text() if (sweep_dir / "report.md").is_file() else "")
    print(f"demo finished in {elapsed / 60:.1f} min; {len(records)} cells, {len(failed)} failed")
    print("wrote:")
    for path in sorted(sweep_dir.glob("*")):
        if path.is_file():
            print(f"  {path}")
    print(
        f"  {rrd}  (collision={metrics.get('collision')}, "
        f"gate_fallback_fraction={metrics.get('gate_fallback_fraction')})"
    )
    print("open the recording with:")
    print(f"  .venv/bin/predguard view {rrd}          # desktop viewer")
    print(f"  .venv/bin/predguard view {rrd} --web    # web viewer on localhost")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
