"""``predguard sweep`` on a seed range that does not start at 0 (the CLI's ``--seeds N`` runs
0..N-1; these tuning seeds are >= 1000): the same RunSpec and run_sweep as the CLI.

``python run_sweep.py LEVEL POLICY FIRST_SEED COUNT OUT`` runs sumo_cross at shift ``LEVEL``,
one worker, episodes ended 5 s after the ego cleared the junction (session 8's
``--end-after-cleared-s 5``).
"""

import sys

from sim.experiments.spec import RunSpec
from sim.experiments.sweep import run_sweep


def main(level: str, policy: str, first: str, count: str, out: str) -> None:
    spec = RunSpec("sumo_cross", end_after_cleared_s=5.0)
    seeds = range(int(first), int(first) + int(count))
    run_sweep(spec, [float(level)], seeds, [policy], out, workers=1, progress=False)


if __name__ == "__main__":
    main(*sys.argv[1:])
