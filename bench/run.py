"""Run every benchmark module ``bench/bench_*.py`` and write one JSON result file.

Each module defines ``run(quick: bool = False) -> dict``. A module that fails is recorded
with its error and the others still run, so one broken benchmark never hides the rest.

Usage: ``python -m bench.run --out logs/bench.json [--quick] [--only sumo,loop]``
"""

from __future__ import annotations

import argparse
import importlib
import json
import platform
import time
import traceback
from datetime import UTC, datetime
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent


def discover() -> list[str]:
    """Names of the benchmark areas (``bench_<area>.py``), sorted."""
    return sorted(p.stem.removeprefix("bench_") for p in BENCH_DIR.glob("bench_*.py"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("logs/bench.json"))
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (smoke run)")
    parser.add_argument("--only", default="", help="comma-separated areas, e.g. sumo,loop")
    args = parser.parse_args()

    areas = discover()
    if args.only:
        wanted = {a.strip() for a in args.only.split(",") if a.strip()}
        unknown = wanted - set(areas)
        if unknown:
            parser.error(f"unknown areas {sorted(unknown)}; available: {', '.join(areas)}")
        areas = [a for a in areas if a in wanted]

    results: dict = {
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": {
            "python": platform.python_version(),
            "cpu": platform.processor(),
            "node": platform.node(),
        },
        "quick": args.quick,
        "areas": {},
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    for area in areas:
        print(f"[bench] {area} ...", flush=True)
        start = time.perf_counter()
        try:
            module = importlib.import_module(f"bench.bench_{area}")
            figures = module.run(quick=args.quick)
            results["areas"][area] = {
                "ok": True,
                "wall_s": round(time.perf_counter() - start, 2),
                **figures,
            }
        except Exception as exc:  # keep going: record the failure next to the others
            results["areas"][area] = {
                "ok": False,
                "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(limit=5),
            }
        print(json.dumps({area: results["areas"][area]}, indent=2, default=str), flush=True)
        args.out.write_text(json.dumps(results, indent=2, default=str))  # after each area
    print(f"[bench] wrote {args.out}")
    failed = [a for a, r in results["areas"].items() if not r.get("ok")]
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
